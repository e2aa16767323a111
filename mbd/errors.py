"""The one exception hierarchy of the toolchain.

Every error that a user can cause derives from :class:`MbdError`; the command line catches exactly
that class, prints the message and exits 2. Messages name the block path, file or field at fault.
"""
from __future__ import annotations


class MbdError(Exception):
    """Base class of every user-facing error."""


class DataTypeError(MbdError):
    """A data type name cannot be parsed, or a type is used where it is not allowed."""


class ParameterError(MbdError):
    """A block parameter is malformed or not representable in its declared type."""


class DiagramError(MbdError):
    """A diagram is structurally invalid. ``path`` is the block path at fault."""

    def __init__(self, message: str, path: str | None = None):
        super().__init__(f"{path}: {message}" if path else message)
        self.path = path


class PortConnectionError(DiagramError):
    """A port is unconnected, connected twice, or connected to something that does not exist."""


class UnconnectedInputError(PortConnectionError):
    """An input port has no driver."""


class MultipleDriversError(PortConnectionError):
    """An input port has more than one driver."""


class TypeMismatchError(DiagramError):
    """A signal's type differs from the type its destination requires, with no explicit conversion."""


class TypeInferenceError(DiagramError):
    """A port's data type could not be inferred from the diagram."""


class SampleTimeError(DiagramError):
    """Conflicting sample times, or a continuous block inside a discrete component."""


class AlgebraicLoopError(DiagramError):
    """A cycle of direct-feedthrough dependencies. ``blocks`` lists every block on the loop."""

    def __init__(self, blocks: list[str]):
        super().__init__("algebraic loop through " + " -> ".join(blocks + blocks[:1]))
        self.blocks = blocks


class PlantError(MbdError):
    """A symbolic plant cannot be lowered, linearized or trimmed. ``path`` is the plant's path."""

    def __init__(self, message: str, path: str | None = None):
        super().__init__(f"{path}: {message}" if path else message)
        self.path = path


class UnsupportedExpressionError(PlantError):
    """A sympy expression has no step-IR lowering. ``expr`` is the offending subexpression."""

    def __init__(self, message: str, path: str | None = None, expr: object = None):
        super().__init__(message, path)
        self.expr = expr


class EquilibriumError(PlantError):
    """The equilibrium / trim solver did not converge (or the problem is malformed)."""


class SimulationError(MbdError):
    """A simulation could not be set up or run."""


class CodegenError(MbdError):
    """The C backend cannot print a program (an unsupported op, an intermediate wider than 64 bits)."""


class SilError(MbdError):
    """A software-in-the-loop build or run failed (compiler error, interface mismatch, sanitizer)."""


class SanitizerError(SilError):
    """A sanitizer reported an error in generated code."""

    def __init__(self, message: str, report: str = "", stdout: str = "", stderr: str = "", returncode: int = 0):
        super().__init__(message)
        self.report, self.stdout, self.stderr, self.returncode = report, stdout, stderr, returncode


class ModelError(MbdError):
    """A model module or scenario cannot be found or is malformed."""


class RequirementError(MbdError):
    """A requirement file is malformed. The message names the file, the line, the requirement ID
    and the field at fault (``requirements/cruise_control.yaml:12: CC-SYS-001: verified_by.scenario:
    ...``); ``file``, ``line``, ``req_id`` and ``field`` hold them."""

    def __init__(self, message: str, file: str | None = None, line: int | None = None,
                 req_id: str | None = None, field: str | None = None):
        where = ""
        if file:
            where = f"{file}:{line}: " if line else f"{file}: "
        who = "".join(f"{x}: " for x in (req_id, field) if x)
        super().__init__(f"{where}{who}{message}")
        self.file, self.line, self.req_id, self.field = file, line, req_id, field


class ExpressionError(MbdError):
    """An assessment expression is not in the whitelisted grammar (signals, numbers, arithmetic,
    comparisons, and/or/not, abs/min/max, always/eventually). ``column`` is 1-based when known."""

    def __init__(self, message: str, text: str = "", column: int | None = None):
        super().__init__(f"{message} in {text!r}" + (f" at column {column}" if column else "") if text else message)
        self.text, self.column = text, column


class AssessmentError(MbdError):
    """An assessment cannot be evaluated (an empty window, a signal missing from the trace)."""


class VerificationError(MbdError):
    """``mbd verify`` cannot run: a feature or ECU that does not exist, an unusable model."""


class OutputFolderError(MbdError):
    """An output folder (``--out``, a build or scratch folder a command writes) cannot be created,
    written or replaced. The message names the folder as the user gave it."""
