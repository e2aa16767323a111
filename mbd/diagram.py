"""Diagrams: blocks wired together, nesting as subsystems; components: what goes onto an ECU.

A :class:`Diagram` is itself a block whose ports are its :class:`Inport` and :class:`Outport`
children, so diagrams nest. Wiring reads like the drawing::

    d = Diagram("cruise")
    plant = d.add(CruisePlant(), "plant")
    ctrl = d.add(cruise_pi(), "ctrl")
    d.connect(plant.out.v, ctrl.inp.v, name="v")      # or: plant.out.v >> ctrl.inp.v
    d.log("v")

Nothing is checked per step: :func:`mbd.compiler.compile_model` validates the whole tree once.
"""
from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from mbd.block import Block, Port, PortRef, SampleTime, as_sample_time
from mbd import fixpt
from mbd.errors import DataTypeError, DiagramError, MbdError, MultipleDriversError, SimulationError
from mbd.types import DataType, parse_type

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import Var

_RESERVED = {"", ".", ".."}


def _check_name(name: str, where: str) -> str:
    if not isinstance(name, str) or name in _RESERVED or "/" in name:
        raise DiagramError(f"invalid block name {name!r} (names must be non-empty and contain no '/')", where)
    return name


def port_type(path: str, what: str, dtype: "DataType | str | None") -> DataType | None:
    """The data type of a port, or a DataTypeError naming the port's block path, the field
    (``dtype``) and the type string: ``ctl/speed: inport dtype: data type 'sfix99_En3': word
    length 99 out of range 1..32``."""
    if dtype is None:
        return None
    try:
        return parse_type(dtype)
    except DataTypeError as e:
        raise DataTypeError(f"{path}: {what} dtype: {e}", block_path=path, field="dtype") from None


class Inport(Block):
    """Boundary input of a diagram. Inside a component it is part of the typed interface: a signal
    of another type that drives it is converted to ``dtype`` (round to nearest, saturate), as an
    ECU's input driver scales a sensor value."""

    def __init__(self, name: str, dtype: "DataType | str | None" = None, unit: str | None = None,
                 rnd: str = "nearest", ovf: str = "saturate"):
        super().__init__(name)
        self.dtype = port_type(name, "inport", dtype)
        self.unit = unit
        try:
            self.rnd, self.ovf = fixpt.check_rounding(rnd), fixpt.check_overflow(ovf)
        except MbdError as e:
            raise DiagramError(f"inport {name!r}: {e}") from None
        self.outputs = [Port("y", self.dtype, unit)]

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:  # lowered by the compiler
        raise AssertionError("Inport is lowered by the compiler")


class Outport(Block):
    """Boundary output of a diagram. ``dtype``, if given, is required of the driving signal."""

    def __init__(self, name: str, dtype: "DataType | str | None" = None, unit: str | None = None):
        super().__init__(name)
        self.dtype = port_type(name, "outport", dtype)
        self.unit = unit
        self.inputs = [Port("u", self.dtype, unit)]

    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        return {}

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {}


def _caller_outside() -> tuple[str, int]:
    """(file, line) of the innermost frame on the stack that is not in this module."""
    here = _caller_outside.__code__.co_filename
    frame = sys._getframe(1)
    while frame.f_back is not None and frame.f_code.co_filename == here:
        frame = frame.f_back
    return frame.f_code.co_filename, frame.f_lineno


class Diagram(Block):
    """A block diagram; used inside another diagram it is a (virtual) subsystem."""

    virtual = True  # flattened by the compiler, never lowered

    def __init__(self, name: str = "model", sample_time: "SampleTime | float | None" = None):
        super().__init__(_check_name(name, name), sample_time)
        self.children: dict[str, Block] = {}
        # (source ref, destination ref) in insertion order
        self.connections: list[tuple[PortRef, PortRef]] = []
        self.signal_names: dict[tuple[int, str], str] = {}
        self.logged: list[tuple[PortRef | str, str | None, str | None]] = []
        #: child name -> (file, line) of the code that added it (:meth:`source_of`)
        self.sources: dict[str, tuple[str, int]] = {}

    # ----------------------------------------------------------------- building
    def add(self, block: Block, name: str | None = None) -> Any:
        """Add ``block`` as a child named ``name`` (default: its own name, or its class name)."""
        if block.parent is not None:
            raise DiagramError(f"block is already part of {block.parent.path}", block.path)
        base = name or block.name or type(block).__name__.lower()
        _check_name(base, self.path)
        if base in self.children:
            raise DiagramError(f"a block named {base!r} already exists", self.path)
        block.name = base
        block.parent = self
        try:
            block.check_declarations()  # with its path known, before anything is lowered
        except MbdError:
            block.parent = None
            raise
        self.children[base] = block
        self.sources[base] = _caller_outside()
        return block

    def source_of(self, name: str) -> tuple[str, int] | None:
        """(file, line) of the ``add`` call that added the child ``name``: the first caller
        outside this module (``inport`` adds its block, the user's code called ``inport``)."""
        return self.sources.get(name)

    def inport(self, name: str, dtype: "DataType | str | None" = None, unit: str | None = None,
               rnd: str = "nearest", ovf: str = "saturate") -> Inport:
        """Add an input port to this diagram; returns the Inport block to wire inside."""
        blk = Inport(name, port_type(f"{self.path}/{name}", "inport", dtype), unit, rnd, ovf)
        self.add(blk, name)
        self.inputs.append(Port(name, blk.dtype, unit))
        return blk

    def outport(self, name: str, dtype: "DataType | str | None" = None, unit: str | None = None) -> Outport:
        """Add an output port to this diagram; returns the Outport block to wire inside."""
        blk = Outport(name, port_type(f"{self.path}/{name}", "outport", dtype), unit)
        self.add(blk, name)
        self.outputs.append(Port(name, blk.dtype, unit))
        return blk

    def _as_source(self, x: Any) -> PortRef:
        ref = x.only_output() if isinstance(x, Block) else x
        if not isinstance(ref, PortRef) or not ref.is_output:
            raise DiagramError(f"connection source {x!r} is not an output port", self.path)
        self._check_member(ref)
        return ref

    def _as_destination(self, x: Any) -> PortRef:
        ref = x.only_input() if isinstance(x, Block) else x
        if not isinstance(ref, PortRef) or ref.is_output:
            raise DiagramError(f"connection destination {x!r} is not an input port", self.path)
        self._check_member(ref)
        return ref

    def _check_member(self, ref: PortRef) -> None:
        if ref.block.parent is not self:
            raise DiagramError(f"port {ref!r} belongs to a block that is not a child of this diagram", self.path)

    def connect(self, *chain: Any, name: str | None = None) -> None:
        """Connect ``chain[0] -> chain[1] -> ...``. Blocks with a single port stand for that port.
        ``name`` names the first source's signal (named signals can be logged by name)."""
        if len(chain) < 2:
            raise DiagramError("connect needs a source and at least one destination", self.path)
        src = self._as_source(chain[0])
        if name is not None:
            self.name_signal(src, name)
        for nxt in chain[1:]:
            dst = self._as_destination(nxt)
            for _, d in self.connections:
                if d.block is dst.block and d.name == dst.name:
                    raise MultipleDriversError(f"input {dst.name!r} already has a driver", dst.block.path)
            self.connections.append((src, dst))
            if nxt is not chain[-1]:
                src = self._as_source(nxt)

    def name_signal(self, ref: Any, name: str) -> None:
        src = self._as_source(ref)
        if not isinstance(name, str) or not name.isidentifier():
            raise DiagramError(f"signal name {name!r} must be an identifier", self.path)
        self.signal_names[(id(src.block), src.name)] = name

    def log(self, *signals: Any, name: str | None = None, unit: str | None = None) -> None:
        """Log signals: an output port reference or the name of a named signal of this diagram."""
        for s in signals:
            if isinstance(s, str):
                self.logged.append((s, name, unit))
            else:
                self.logged.append((self._as_source(s), name, unit))

    def find(self, path: str) -> Block:
        """The descendant at ``a/b/c`` relative to this diagram."""
        node: Block = self
        for part in path.split("/"):
            if not isinstance(node, Diagram) or part not in node.children:
                raise DiagramError(f"no block {path!r}", self.path)
            node = node.children[part]
        return node

    def components(self) -> "dict[str, Component]":
        """Every component below this diagram, by its path relative to it (``cruise_ctrl``,
        ``chassis/abs_ctrl``), in insertion order; a component's own inside is not searched."""
        found: dict[str, Component] = {}

        def walk(d: Diagram, prefix: str) -> None:
            for name, child in d.children.items():
                if isinstance(child, Component):
                    found[prefix + name] = child
                elif isinstance(child, Diagram):
                    walk(child, prefix + name + "/")

        walk(self, "")
        return found

    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        # a diagram is flattened; never asked
        raise AssertionError("diagrams are flattened before type propagation")


class Component(Diagram):
    """A discrete subsystem with a typed interface, the unit that becomes one C module on an ECU.

    Every block inside with an inherited sample time runs at the component's ``period``; a block
    with continuous states or a continuous sample time inside is an error. Its implementation
    (MIL-float, MIL-fixed, later SIL) is chosen when simulating, without touching the harness.
    """

    def __init__(self, name: str, period: float, offset: float = 0.0):
        ts = as_sample_time((period, offset))
        super().__init__(name, ts)

    @property
    def period(self) -> float:
        return self.sample_time.period


def require_no_inputs(d: Diagram) -> None:
    if d.inputs:
        raise SimulationError(f"{d.path}: a model to simulate must have no inports "
                              f"(it has {', '.join(p.name for p in d.inputs)})")
