"""What the C printer hands to the templates: a component as C declarations and statements.

``codegen.cprint`` turns a component's step IR into a :class:`ComponentCode`; the jinja2
templates in ``codegen/templates`` lay it out as ``<comp>.h`` / ``<comp>.c``. Every name in here is
already a sanitized, unique C identifier, and every text that came from the model (block paths,
units, descriptions) is already safe to place inside a C comment.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union

from codegen.cast import CLiteral, CStmt, node_of
from mbd.types import DataType


@dataclass(frozen=True)
class CField:
    """One member of a struct: ``ctype name;  /* comment */``."""

    name: str
    ctype: str
    comment: str
    #: the C initializer (literal) for state and calibration members, "" otherwise; the C printer's
    #: is a :class:`codegen.cast.CText` whose ``node`` is the :class:`codegen.cast.CLiteral` with the
    #: stored value and the data type (what the comments' real values are computed from)
    init: str = ""
    #: the model name of the signal, state or parameter (for the manifest)
    model_name: str = ""
    #: the data type name (``sfix16_En8``) and its scaling, for the manifest
    type_name: str = ""
    frac: int = 0
    unit: str | None = None
    #: the physical value of a calibration (for the manifest and the comment)
    value: float | None = None

    @property
    def stored(self) -> Any:
        """The stored value the initializer stands for (None when the printer gave plain text)."""
        lit = node_of(self.init)
        return lit.value if isinstance(lit, CLiteral) else None

    @property
    def dtype(self) -> DataType | None:
        """The data type of the initializer's stored value (None when the printer gave plain text)."""
        lit = node_of(self.init)
        return lit.type if isinstance(lit, CLiteral) else None


@dataclass(frozen=True)
class CRate:
    """One ``<comp>_step_<suffix>`` function: its period and its body, statement by statement."""

    suffix: str                 # e.g. "10ms"
    period: float               # seconds
    offset: float               # seconds
    period_ticks: int           # in ECU base ticks (filled by the packager; 0 until then)
    #: the statements: :mod:`codegen.cast` nodes; a ``str`` is a statement as text, without
    #: indentation (comment lines start with "/*"), still accepted from printers that write text
    body: tuple[Union[CStmt, str], ...]


@dataclass(frozen=True)
class ComponentCode:
    """A component as C: identifiers, struct members, step functions and what they use."""

    name: str                   # the C prefix, e.g. "cruise_ctrl"
    model_path: str             # e.g. "cruise/cruise_ctrl"
    inputs: tuple[CField, ...]
    outputs: tuple[CField, ...]
    states: tuple[CField, ...]
    calibrations: tuple[CField, ...]
    rates: tuple[CRate, ...]
    #: runtime helpers (from codegen/runtime/mbd_fixpt.h) the step code calls
    helpers: frozenset[str] = field(default_factory=frozenset)
    #: static functions and tables (lookup breakpoints and values): C definitions, one per entry;
    #: a :class:`codegen.cast.CText` carrying its :class:`codegen.cast.CFunction` is printed from it
    tables: tuple[str, ...] = ()
    uses_float: bool = False
    uses_math_h: bool = False
    #: requirement IDs per block path, and under ``model_path`` those of the component itself
    #: (``codegen.cprint.trace_requirements``): the IDs in the block comments, the file headers
    #: and the manifest; empty without requirement traces
    requirements: dict[str, tuple[str, ...]] = field(default_factory=dict)
