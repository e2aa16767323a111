"""From a diagram tree to a validated, sorted, lowered :class:`Program` of step IR.

Validation happens here, once, never per step:

1. **flatten** the tree into leaf blocks with paths (``cruise/ctrl/pi``), resolving every input
   through subsystem boundaries (unconnected inputs and missing drivers are reported here);
2. resolve **sample times** (inheritance from inputs or from the enclosing component; continuous
   blocks in components, mixed discrete rates without a rate transition are errors);
3. propagate **data types** to a fixed point, then check declared input types;
4. quantize **calibration parameters** (errors if not representable; precision-loss diagnostics);
5. **sort** by direct feedthrough (an algebraic loop names every block on it; ties are broken by
   rate, fastest first, then insertion order);
6. **lower** each block's output, update and derivative code through a :class:`Builder`;
7. remove **dead code** (docs/ir.md): blocks and ops that reach no outport, logged signal or live
   state, each removed block reported as a :class:`Diagnostic`.
"""
from __future__ import annotations

import enum
import heapq
import math
from dataclasses import dataclass, field
from fractions import Fraction

from mbd import fixpt
from mbd.fixpt import Comparison
from mbd.block import (CONSTANT, CONTINUOUS, Block, Calibration, CheckContext, Checked, PortRef, SampleTime,
                       seconds_to_fraction)
from mbd.builder import Diagnostic as Diagnostic, PrecisionLoss as PrecisionLoss  # re-exported: part of Program
from mbd.builder import Builder, is_overridden, precision_diagnostic, precision_lost
from mbd.diagram import Component, Diagram, Inport, Outport
from mbd.errors import (AlgebraicLoopError, DiagramError, MbdError, MultipleDriversError, ParameterError,
                        SampleTimeError, TypeInferenceError, TypeMismatchError, UnconnectedInputError)
from mbd.ir import CompileMode, Op, OpKind, Param, State, StateKind, Var
from mbd.types import DOUBLE, DataType

#: the compile modes (members of :class:`~mbd.ir.CompileMode`)
MODES: tuple[CompileMode, ...] = tuple(CompileMode)


class BlockRole(enum.StrEnum):
    """What a leaf block is to the program, as far as the backends care.

    The values are the words used while flattening (a ``StrEnum``, so they compare equal to them)."""

    #: an inport of the compiled diagram itself: its value is an input of the program
    ROOT_INPORT = "root-inport"
    #: an outport of the compiled diagram itself: its driver's value is an output of the program
    ROOT_OUTPORT = "root-outport"
    #: an inport of a component inside a larger model: converts the outside value to the
    #: interface type; it stays in the program when the component is implemented outside (SIL)
    BOUNDARY_INPORT = "boundary-inport"
    #: every other block
    ORDINARY = "ordinary"


class RateKind(enum.Enum):
    CONSTANT = "constant"
    DISCRETE = "discrete"
    CONTINUOUS = "continuous"


@dataclass(frozen=True)
class Rate:
    """When a block's code runs: once before the first tick (constant), at the hits of discrete
    rate ``index`` (an index into :attr:`Program.rates`), or at every tick and RK4 stage
    (continuous). Build one with :meth:`constant`, :meth:`continuous` or :meth:`discrete`."""

    kind: RateKind
    index: int | None = None

    def __post_init__(self) -> None:
        if (self.kind is RateKind.DISCRETE) != (self.index is not None):
            raise ValueError(f"a {self.kind.value} rate {'needs' if self.index is None else 'has no'} index")
        if self.index is not None and (isinstance(self.index, bool) or not isinstance(self.index, int)
                                       or self.index < 0):
            raise ValueError(f"a discrete rate index is an int >= 0, got {self.index!r}")

    @staticmethod
    def constant() -> "Rate":
        return Rate(RateKind.CONSTANT)

    @staticmethod
    def continuous() -> "Rate":
        return Rate(RateKind.CONTINUOUS)

    @staticmethod
    def discrete(index: int) -> "Rate":
        return Rate(RateKind.DISCRETE, index)

    @property
    def is_constant(self) -> bool:
        return self.kind is RateKind.CONSTANT

    @property
    def is_continuous(self) -> bool:
        return self.kind is RateKind.CONTINUOUS

    @property
    def is_discrete(self) -> bool:
        return self.kind is RateKind.DISCRETE

    def __str__(self) -> str:
        return f"rate {self.index}" if self.index is not None else self.kind.value


@dataclass(eq=False)
class Leaf:
    """A non-virtual block of the flattened diagram."""

    block: Block
    path: str
    index: int
    component: Component | None
    drivers: dict[str, tuple["Leaf", str]] = field(default_factory=dict)
    sample: SampleTime | None = None
    in_types: dict[str, DataType | None] = field(default_factory=dict)
    out_types: dict[str, DataType | None] = field(default_factory=dict)
    #: the output types before the data type override (they choose parameter and accumulator types)
    declared_out_types: dict[str, DataType | None] = field(default_factory=dict)
    role: BlockRole = BlockRole.ORDINARY
    #: what the block's check() returned: its normalized structural parameters and derived
    #: calibrations (never written onto the block)
    checked: Checked = field(default_factory=Checked)


@dataclass(eq=False)
class BlockCode:
    """The lowered code of one leaf block: what the backends need of it, not the block itself."""

    path: str
    role: BlockRole
    kind: str                  # the block's class name (``UnitDelay``): part of the model hash
    sample: SampleTime
    rate: Rate
    component: str | None      # path of the enclosing component
    outputs: dict[str, Var]
    output_ops: list[Op]
    update_ops: list[Op]
    derivative_ops: list[Op]


@dataclass(frozen=True)
class Signal:
    name: str
    var: Var
    unit: str | None
    source: str                # block path and port of the driver


@dataclass(frozen=True)
class ComponentIO:
    """A component's boundary inside a model: the var of each inport after its conversion to the
    interface type, and the var that drives each outport, in declaration order."""

    path: str
    inports: tuple[tuple[str, Var], ...]
    outports: tuple[tuple[str, Var], ...]


@dataclass(eq=False)
class Program:
    """A whole model (or one component) as step IR, ready for a backend."""

    name: str
    mode: str
    blocks: list[BlockCode]
    states: list[State]
    params: list[Param]
    rates: list[SampleTime]                 # discrete rates, rate-monotonic (fastest first)
    signals: list[Signal]                   # logged signals
    inputs: list[tuple[str, Var, str | None]]   # root inports: name, var, unit
    outputs: list[tuple[str, Var, str | None]]  # root outports: name, var, unit
    diagnostics: list[Diagnostic]
    base_tick: Fraction                     # seconds per base tick
    components: list[str]
    #: per component path (components inside a larger model): the vars at its boundary
    component_io: dict[str, "ComponentIO"] = field(default_factory=dict)
    #: per leaf block path (dead blocks included): the resolved sample time and what its check()
    #: returned -- the resolved facts the compiler keeps here instead of on the blocks
    sample_times: dict[str, SampleTime] = field(default_factory=dict)
    checked: dict[str, Checked] = field(default_factory=dict)

    def rate_ticks(self, rate: SampleTime) -> tuple[int, int]:
        """(period, offset) of a discrete rate in base ticks, exact."""
        p = rate.exact_period / self.base_tick
        o = rate.exact_offset / self.base_tick
        assert p.denominator == 1 and o.denominator == 1
        return int(p), int(o)

    @property
    def continuous_states(self) -> list[State]:
        return [s for s in self.states if s.kind == StateKind.CONTINUOUS]

    @property
    def discrete_states(self) -> list[State]:
        return [s for s in self.states if s.kind == StateKind.DISCRETE]


# ===================================================================== flattening
def _connection_index(d: Diagram) -> dict[tuple[int, str], PortRef]:
    idx: dict[tuple[int, str], PortRef] = {}
    for src, dst in d.connections:
        key = (id(dst.block), dst.name)
        if key in idx:
            raise MultipleDriversError(f"input {dst.name!r} has more than one driver", dst.block.path)
        idx[key] = src
    return idx


class _Flattener:
    def __init__(self, root: Diagram):
        self.root = root
        self.leaves: list[Leaf] = []
        self.leaf_of: dict[int, Leaf] = {}
        self.conn: dict[int, dict[tuple[int, str], PortRef]] = {}
        self.required: list[tuple[str, DataType, Leaf, str]] = []  # component outport type checks
        self._components: list[Component] = []
        self._walk(root, root if isinstance(root, Component) else None)
        for leaf in self.leaves:
            for p in leaf.block.inputs:
                leaf.drivers[p.name] = self.resolve_input(leaf.block, p.name)
            if leaf.role == "boundary-inport":  # driven from outside the component
                leaf.drivers["u"] = self.resolve_input(leaf.block.parent, leaf.block.name)
        for comp in self._components:  # a component's interface is typed, and checked even if unused
            for child in comp.children.values():
                if isinstance(child, Outport) and child.dtype is None:
                    raise DiagramError("a component outport needs a data type (its interface is typed)", child.path)
                if isinstance(child, Outport) and comp is not root:
                    drv = self.resolve_input(child, "u")
                    self.required.append((child.path, child.dtype, drv[0], drv[1]))

    def _walk(self, d: Diagram, comp: Component | None) -> None:
        self.conn[id(d)] = _connection_index(d)
        if isinstance(d, Component):
            self._components.append(d)
        for child in d.children.values():
            if isinstance(child, Diagram):
                if isinstance(child, Component) and comp is not None:
                    raise DiagramError("components cannot be nested inside components", child.path)
                self._walk(child, child if isinstance(child, Component) else comp)
                continue
            role = BlockRole.ORDINARY
            if isinstance(child, Inport):
                if d is self.root:
                    role = BlockRole.ROOT_INPORT
                elif isinstance(d, Component):
                    role = BlockRole.BOUNDARY_INPORT
                    if child.dtype is None:
                        raise DiagramError("a component inport needs a data type (its interface is typed)", child.path)
                else:
                    continue  # virtual
            elif isinstance(child, Outport):
                if d is not self.root:
                    continue  # virtual
                role = BlockRole.ROOT_OUTPORT
            leaf = Leaf(child, child.path, len(self.leaves), comp, role=role)
            self.leaves.append(leaf)
            self.leaf_of[id(child)] = leaf

    def resolve_input(self, blk: Block, port: str) -> tuple[Leaf, str]:
        """The leaf output that drives input ``port`` of ``blk`` (through subsystem boundaries)."""
        parent: Diagram = blk.parent
        src = self.conn[id(parent)].get((id(blk), port))
        if src is None:
            raise UnconnectedInputError(f"input {port!r} is not connected", blk.path)
        return self.resolve_output(src.block, src.name)

    def resolve_output(self, blk: Block, port: str) -> tuple[Leaf, str]:
        if isinstance(blk, Diagram):
            outport = blk.children[port]
            assert isinstance(outport, Outport)
            return self.resolve_input(outport, "u")
        if id(blk) in self.leaf_of:
            return self.leaf_of[id(blk)], port
        assert isinstance(blk, Inport)  # a virtual inport: continue outside its diagram
        return self.resolve_input(blk.parent, blk.name)


# ===================================================================== sample times
def _resolve_sample_times(leaves: list[Leaf]) -> None:
    for leaf in leaves:
        blk, ts = leaf.block, leaf.block.sample_time
        if leaf.component is not None:
            if blk.continuous_states or ts.kind == "continuous":
                raise SampleTimeError("a continuous block cannot sit inside a discrete component "
                                      f"({leaf.component.path})", leaf.path)
            if ts.kind == "inherited" or leaf.role == "boundary-inport":
                ts = leaf.component.sample_time
        if blk.continuous_states and ts.kind == "inherited":
            ts = CONTINUOUS
        if ts.kind != "inherited":
            leaf.sample = ts

    def combine(leaf: Leaf, partial: bool) -> SampleTime | None:
        srcs = [d.sample for d, _ in leaf.drivers.values()]
        if not partial and any(s is None for s in srcs):
            return None
        known = [s for s in srcs if s is not None and s.kind != "constant"]
        if any(s.kind == "continuous" for s in known):
            return CONTINUOUS
        rates = sorted(set(known), key=SampleTime.rank)  # exact: 0.3 and 3*0.1 are one rate
        if len(rates) > 1:
            listed = ", ".join(str(s) for s in rates)
            raise SampleTimeError(f"inherits conflicting sample times from its inputs ({listed}); "
                                  "insert a RateTransition block", leaf.path)
        if rates:
            return rates[0]
        if srcs and all(s is not None for s in srcs):
            return CONSTANT
        if not srcs:
            return CONTINUOUS if leaf.block.time_dependent else CONSTANT
        return None

    for partial in (False, True):
        changed = True
        while changed:
            changed = False
            for leaf in leaves:
                if leaf.sample is None:
                    ts = combine(leaf, partial)
                    if ts is not None:
                        leaf.sample = ts
                        changed = True
    for leaf in leaves:
        if leaf.sample is None:
            leaf.sample = CONTINUOUS
    for leaf in leaves:
        for port, (drv, _) in leaf.drivers.items():
            a, b = drv.sample, leaf.sample
            if (a.is_discrete and b.is_discrete and a != b  # exact fractions (SampleTime equality)
                    and not getattr(leaf.block, "rate_transition", False)):
                raise SampleTimeError(f"runs at {b} but its input {port!r} is driven by {drv.path} at {a}; "
                                      "insert a RateTransition block", leaf.path)


# ===================================================================== data types
def _propagate_types(leaves: list[Leaf], required: list[tuple[str, DataType, Leaf, str]],
                     override: bool = False) -> None:
    """Propagate output types to a fixed point, then check them (declared types).

    With ``override`` (the second pass of a float-mode compile), every output of a block inside a
    component takes its overridden type, and the types downstream of components follow: a harness
    block that inherits its type from a component output sees the double that output is in
    MIL-float. The checks were made on the declared types and are not repeated."""
    changed = True
    rounds = 0
    while changed:
        changed = False
        rounds += 1
        if rounds > 4 * len(leaves) + 8:  # types only settle or flip; a flip-flop is an error
            flipping = [l.path for l in leaves if l.out_types and l.block.outputs][:5]
            raise TypeInferenceError(f"data types do not settle (they keep changing around a loop through "
                                     f"{', '.join(flipping)}); declare a type on the loop")
        for leaf in leaves:
            ins = {p: d.out_types.get(dp) for p, (d, dp) in leaf.drivers.items()}
            if ins != leaf.in_types:
                leaf.in_types = ins
                changed = True
            if leaf.role in ("root-inport", "boundary-inport"):
                outs = {"y": leaf.block.dtype if leaf.block.dtype is not None else
                        (None if leaf.role == "boundary-inport" else DOUBLE)}
            elif leaf.role == "root-outport":
                outs = {}
            else:
                try:
                    outs = leaf.block.output_types(dict(ins))
                except MbdError:
                    raise
                except (ValueError, TypeError) as e:
                    raise DiagramError(str(e), leaf.path) from None
            for k, v in outs.items():
                if override and v is not None and leaf.component is not None and is_overridden(v):
                    v = DOUBLE
                if v is not None and leaf.out_types.get(k) != v:
                    leaf.out_types[k] = v
                    changed = True
    if override:
        return
    for leaf in leaves:
        for p in leaf.block.outputs:
            if leaf.out_types.get(p.name) is None:
                raise TypeInferenceError(f"cannot infer the data type of output {p.name!r}; declare it", leaf.path)
        for p in leaf.block.inputs:
            drv, dp = leaf.drivers[p.name]
            got = drv.out_types[dp]
            if p.dtype is not None and got != p.dtype:
                raise TypeMismatchError(f"input {p.name!r} requires {p.dtype.name} but {drv.path} drives it "
                                        f"with {got.name}; insert a DataTypeConversion block", leaf.path)
    for path, want, drv, dp in required:
        got = drv.out_types[dp]
        if got != want:
            raise TypeMismatchError(f"outport requires {want.name} but {drv.path} drives it with {got.name}; "
                                    "insert a DataTypeConversion block", path)


def infer_output_types(block: Block, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
    """The output types compiling gives ``block`` (a block inside a diagram, not an inport or an
    outport of one) when its inputs have ``input_types`` (input port name -> type; ``None`` or a
    missing port: not known yet): by output port name, ``None`` where the rule cannot tell yet.

    It is the rule of one step of the type propagation of :func:`compile_model`, in declared types
    (before MIL-float's override to double): the block's :meth:`~mbd.block.Block.output_types`,
    whose ``ValueError`` or ``TypeError`` becomes a :class:`DiagramError` naming the block's path.
    It does not check the inputs against the ports' required types; compiling does."""
    ins = {p.name: input_types.get(p.name) for p in block.inputs}
    try:
        return dict(block.output_types(ins))
    except DiagramError:
        raise
    except (ValueError, TypeError) as e:
        raise DiagramError(str(e), block.path) from None


# ===================================================================== parameters
def _quantize_calibrations(leaf: Leaf, override: bool, diags: list[Diagnostic],
                           tolerance: float | None = None) -> dict[str, Param]:
    out: dict[str, Param] = {}
    base = leaf.component.path if leaf.component is not None else None
    cals: dict[str, Calibration] = {**leaf.block.calibrations, **leaf.checked.calibrations}
    for name, cal in cals.items():
        rel = leaf.path[len(base) + 1:] if base and leaf.path.startswith(base + "/") else leaf.path
        pname = f"{rel}/{name}"
        declared = cal.dtype
        if declared is None:
            declared = fixpt.best_precision_type(cal.value, 16) if leaf.component is not None else DOUBLE
        try:
            q = fixpt.quantize_parameter(cal.value, declared, name=f"{leaf.path}: calibration {name!r}")
        except ParameterError:
            raise
        if precision_lost(q, tolerance) and not override:
            diags.append(precision_diagnostic(leaf.path, "calibration", name, cal.value, declared, q))
        if override and is_overridden(declared):
            out[name] = Param(pname, DOUBLE, cal.value, float(cal.value), leaf.path, cal.unit, cal.description)
        else:
            out[name] = Param(pname, declared, cal.value, q.stored, leaf.path, cal.unit, cal.description)
    return out


# ===================================================================== sorting
def _rate_rank(ts: SampleTime) -> tuple:
    """Tie-break of the sort: constant, discrete fastest first (exact periods), continuous."""
    return ts.rank()


def _sort(leaves: list[Leaf], root: Diagram, slow_to_fast_edges: bool = False) -> list[Leaf]:
    """Blocks in execution order (direct feedthrough), with every component atomic.

    A component runs as a unit, as its step function does on the ECU: all its inputs are computed
    before any of its blocks, and every block outside that reads one of its outputs runs after all
    of its blocks. (So a loop through a component needs a delay outside it, whatever the
    component's internal feedthrough.)"""
    edges: set[tuple[int, int]] = set()
    feedthrough_drivers: dict[int, set[int]] = {}
    for leaf in leaves:
        ft = leaf.block.direct_feedthrough() if leaf.role is BlockRole.ORDINARY else set(leaf.drivers)
        if not slow_to_fast_edges and getattr(leaf.block, "rate_transition", False) and leaf.sample.is_discrete:
            # slow to fast: the fast side reads what the slow rate last computed, as the faster
            # task does on the ECU (it runs first at a tick where both are due): no ordering
            ft = {port for port in ft if not (leaf.drivers[port][0].sample.is_discrete
                                              and leaf.drivers[port][0].sample.exact_period
                                              > leaf.sample.exact_period)}
        feedthrough_drivers[leaf.index] = {leaf.drivers[port][0].index for port in ft}
        edges.update((d, leaf.index) for d in feedthrough_drivers[leaf.index])
    members: dict[str, list[Leaf]] = {}
    for leaf in leaves:
        if leaf.component is not None and leaf.component is not root:
            members.setdefault(leaf.component.path, []).append(leaf)
    for path, inside in members.items():
        ids = {l.index for l in inside}
        drivers = {d.index for l in inside if l.role == "boundary-inport" for d, _ in l.drivers.values()}
        consumers = {l.index for l in leaves if l.index not in ids and feedthrough_drivers[l.index] & ids}
        edges.update((d, i) for d in drivers for i in ids)
        edges.update((i, c) for i in ids for c in consumers)
    by_index = {l.index: l for l in leaves}
    succ: dict[int, list[Leaf]] = {l.index: [] for l in leaves}
    indeg = {l.index: 0 for l in leaves}
    for a, b in sorted(edges):
        if a != b:
            succ[a].append(by_index[b])
            indeg[b] += 1
    heap = [(_rate_rank(l.sample), l.index) for l in leaves if indeg[l.index] == 0]
    heapq.heapify(heap)
    order: list[Leaf] = []
    while heap:
        _, i = heapq.heappop(heap)
        order.append(by_index[i])
        for nxt in succ[i]:
            indeg[nxt.index] -= 1
            if indeg[nxt.index] == 0:
                heapq.heappush(heap, (_rate_rank(nxt.sample), nxt.index))
    if len(order) < len(leaves):
        raise AlgebraicLoopError(_find_cycle([l for l in leaves if indeg[l.index] > 0], succ))
    return order


def _find_cycle(stuck: list[Leaf], succ: dict[int, list[Leaf]]) -> list[str]:
    """One dependency cycle among the blocks left unsorted, as block paths in flow order."""
    inside = {l.index for l in stuck}
    start = stuck[0]
    # Walk successors inside the stuck set until a node repeats: every stuck node has a stuck
    # predecessor, so walking *backwards* always finds a cycle; walking forward may dead-end.
    pred: dict[int, list[Leaf]] = {i: [] for i in inside}
    for i in inside:
        for n in succ[i]:
            if n.index in inside:
                pred[n.index].append(next(l for l in stuck if l.index == i))
    seen: dict[int, int] = {}
    path: list[Leaf] = []
    node = start
    while node.index not in seen:
        seen[node.index] = len(path)
        path.append(node)
        node = min(pred[node.index], key=lambda l: l.index)
    cycle = path[seen[node.index]:]
    cycle.reverse()
    return [l.path for l in cycle]


# ===================================================================== lowering
def _base_tick(leaves: list[Leaf], solver_step: float | None) -> Fraction:
    vals = []
    for l in leaves:
        if l.sample.is_discrete:
            vals.append(l.sample.exact_period)
            if l.sample.exact_offset:
                vals.append(l.sample.exact_offset)
    if solver_step is not None:
        vals.append(seconds_to_fraction(solver_step))
    if not vals:
        return Fraction(1, 1000)
    g = vals[0]
    for v in vals[1:]:
        g = Fraction(math.gcd(g.numerator * v.denominator, v.numerator * g.denominator),
                     g.denominator * v.denominator)
    return g


def compile_model(root: Diagram, mode: str = "float", solver_step: float | None = None,
                  precision_tolerance: float | None = None) -> Program:
    """Validate ``root`` and lower it to a :class:`Program`.

    ``mode`` chooses how components compute: ``"float"`` (every fixed-point type overridden to
    double: MIL-float) or ``"fixed"`` (their declared types: MIL-fixed). Blocks outside components
    always use their declared types. ``solver_step`` (seconds) joins the base tick for fixed-step
    integration. ``precision_tolerance`` is the precision-loss threshold: a parameter whose
    quantization has a larger relative error is a :class:`Diagnostic` with a ``loss``; None (the
    default) means one LSB of its type relative to full scale (:func:`precision_lost`).
    """
    if mode not in MODES:
        raise DiagramError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}", root.path)
    fl = _Flattener(root)
    leaves = fl.leaves
    _resolve_sample_times(leaves)
    for leaf in leaves:
        assert leaf.sample is not None
        ctx = CheckContext(leaf.path, leaf.sample,
                           {p: d.sample for p, (d, _) in leaf.drivers.items() if d.sample is not None},
                           leaf.component is not None)
        leaf.checked = leaf.block.check(ctx)
        if not isinstance(leaf.checked, Checked):
            raise DiagramError(f"internal: {type(leaf.block).__name__}.check returned {leaf.checked!r}, "
                               "not a Checked", leaf.path)
    _propagate_types(leaves, fl.required)
    for leaf in leaves:
        leaf.declared_out_types = dict(leaf.out_types)
    if mode == "float":
        _propagate_types(leaves, fl.required, override=True)
    # Execution order: a slow-to-fast rate transition is not ordered after its slow driver. The
    # lowering order is: every block after the blocks whose vars it reads.
    order = _sort(leaves, root, slow_to_fast_edges=True)
    execution = _sort(leaves, root)

    # one rate per exact (period, offset): SampleTime equality and order are on fractions
    rate_list = sorted({l.sample for l in leaves if l.sample.is_discrete}, key=SampleTime.rank)
    rate_index = {r: i for i, r in enumerate(rate_list)}

    b = Builder()
    b.precision_tolerance = precision_tolerance
    diags: list[Diagnostic] = []
    params: list[Param] = []
    outvars: dict[tuple[int, str], Var] = {}
    codes: list[BlockCode] = []
    inputs: list[tuple[str, Var, str | None]] = []
    outputs: list[tuple[str, Var, str | None]] = []

    def setup(leaf: Leaf) -> None:
        b.origin = leaf.path
        b.block = leaf.block
        b.sample = leaf.sample
        b.override_double = mode == "float" and leaf.component is not None
        b.port_types = {(k, False): v for k, v in leaf.in_types.items()}
        b.port_types.update({(k, True): v for k, v in leaf.out_types.items()})
        b.declared_out_types = dict(leaf.declared_out_types)
        b.checked = leaf.checked.values

    def rate_of(leaf: Leaf) -> Rate:
        s = leaf.sample
        if s.is_discrete:
            return Rate.discrete(rate_index[s])
        return Rate.constant() if s.kind == "constant" else Rate.continuous()

    for leaf in order:
        setup(leaf)
        b.block_params = _quantize_calibrations(leaf, b.override_double, diags, precision_tolerance)
        params.extend(b.block_params.values())
        b.ops = []
        blk = leaf.block
        if leaf.role is BlockRole.ROOT_INPORT:
            v = b.emit_input(blk.name, b.t(leaf.out_types["y"]), hint=blk.name)
            outs = {"y": v}
            inputs.append((blk.name, v, blk.unit))
        elif leaf.role is BlockRole.BOUNDARY_INPORT:
            drv, dp = leaf.drivers["u"]
            src = outvars[(id(drv), dp)]
            outs = {"y": b.convert(src, leaf.out_types["y"], blk.rnd, blk.ovf, hint=blk.name)}
        elif leaf.role is BlockRole.ROOT_OUTPORT:
            drv, dp = leaf.drivers["u"]
            outputs.append((blk.name, outvars[(id(drv), dp)], blk.unit))
            outs = {}
        else:
            u = {p: outvars[(id(d), dp)] for p, (d, dp) in leaf.drivers.items()
                 if p in blk.direct_feedthrough()}
            outs = blk.output(b, u) or {}
        if leaf.sample.is_discrete:
            # a discrete output holds between hits, so it must be a var of its own: a lowering
            # that returns another block's var (an identity conversion, a one-input sum, a
            # component inport in float mode) would otherwise follow that var every tick
            defined = {op.dst.id for op in b.ops if op.dst is not None}
            outs = {k: v if v.id in defined else b.copy(v) for k, v in outs.items()}
        want = {p.name for p in blk.outputs}
        if set(outs) != want:
            raise DiagramError(f"internal: block lowered outputs {sorted(outs)} but declares {sorted(want)}", leaf.path)
        for k, v in outs.items():
            if v.type != b.out_type(k):
                raise DiagramError(f"internal: output {k!r} lowered as {v.type.name}, declared "
                                   f"{b.out_type(k).name}", leaf.path)
            outvars[(id(leaf), k)] = v
        codes.append(BlockCode(leaf.path, leaf.role, type(blk).__name__, leaf.sample, rate_of(leaf),
                               leaf.component.path if leaf.component else None, outs, b.ops, [], []))
    for leaf, code in zip(order, codes):
        if leaf.role is not BlockRole.ORDINARY:
            continue
        setup(leaf)
        b.block_params = {p.name.rsplit("/", 1)[-1]: p for p in params if p.origin == leaf.path}
        u = {p: outvars[(id(d), dp)] for p, (d, dp) in leaf.drivers.items()}
        b.ops = []
        leaf.block.update(b, u)
        code.update_ops = b.ops
        b.ops = []
        leaf.block.derivatives(b, u)
        code.derivative_ops = b.ops
        if code.update_ops and not leaf.sample.is_discrete:
            raise SampleTimeError(f"has discrete states but resolves to a {leaf.sample} sample time, where "
                                  "its update would never run: give it a discrete sample_time or place it "
                                  "inside a Component", leaf.path)
        if any(op.kind == "update" for op in code.derivative_ops) or \
                any(op.kind == "derivative" for op in code.update_ops):
            raise DiagramError("internal: state updates and derivatives emitted in the wrong phase", leaf.path)

    diags.extend(dict.fromkeys(b.diagnostics))
    position = {leaf.index: k for k, leaf in enumerate(execution)}
    boundary = {id(code) for leaf, code in zip(order, codes) if leaf.role is not BlockRole.ORDINARY}
    codes = [code for _, code in sorted(zip(order, codes), key=lambda lc: position[lc[0].index])]
    signals = _logged_signals(root, fl, outvars)
    comps = sorted({l.component.path for l in leaves if l.component is not None})
    io: dict[str, ComponentIO] = {}
    for comp in fl._components:
        if comp is root:
            continue
        ins = tuple((c.name, outvars[(id(fl.leaf_of[id(c)]), "y")]) for c in comp.children.values()
                    if isinstance(c, Inport))
        outs = []
        for c in comp.children.values():
            if isinstance(c, Outport):
                drv, dp = fl.resolve_input(c, "u")
                outs.append((c.name, outvars[(id(drv), dp)]))
        io[comp.path] = ComponentIO(comp.path, ins, tuple(outs))
    roots = [sig.var for sig in signals] + [v for _, v, _ in outputs]
    roots += [v for cio in io.values() for _, v in cio.inports + cio.outports]
    _fold_self_comparisons(codes)
    codes, states, params = _remove_dead_code(codes, b.states, params, roots, boundary, diags)
    return Program(root.name, mode, codes, states, params, rate_list, signals, inputs, outputs, diags,
                   _base_tick(leaves, solver_step), comps, io,
                   {l.path: l.sample for l in leaves if l.sample is not None},
                   {l.path: l.checked for l in leaves})


#: x op x for one exact value x: ``==``, ``<=``, ``>=`` hold, ``!=``, ``<``, ``>`` do not
_SELF_COMPARISON = {Comparison.EQ: 1, Comparison.LE: 1, Comparison.GE: 1,
                    Comparison.NE: 0, Comparison.LT: 0, Comparison.GT: 0}


def _fold_self_comparisons(codes: list[BlockCode]) -> None:
    """Replace each op whose result is the same for every value of its one operand, read twice
    (one signal on both inputs of a RelationalOperator or a logical XOR), by that constant.

    * ``cmp(x, x)`` of a fixed-point, integer or boolean x is ``_SELF_COMPARISON[op]`` (R9: the
      exact values are compared, so x equals itself);
    * ``cmp(x, x)`` of a floating x with ``<`` or ``>`` is 0 (false for NaN too); the other
      floating comparisons depend on whether x is NaN and stay;
    * ``xor(x, x)`` is 0.

    Both backends then run the constant, so they still agree; the operand is no longer read by
    that op, so the dead-code pass below can remove what only fed it (C would otherwise keep an
    unused local, or print a self-comparison compilers warn about)."""
    for code in codes:
        for ops in (code.output_ops, code.update_ops):
            for i, op in enumerate(ops):
                if len(op.args) != 2 or op.args[0].id != op.args[1].id or op.dst is None:
                    continue
                x = op.args[0]
                if op.kind == OpKind.CMP and (not x.type.is_float or op.attrs["op"] in (Comparison.LT, Comparison.GT)):
                    value = _SELF_COMPARISON[op.attrs["op"]]
                elif op.kind == "xor":
                    value = 0
                else:
                    continue
                ops[i] = Op(OpKind.CONST, op.dst, (), {"value": value}, op.origin)


DEAD_BLOCK_MESSAGE = ("dead block removed: none of its outputs reaches an outport, a logged signal or "
                      "the state of a live block")


def _remove_dead_code(codes: list[BlockCode], states: list[State], params: list[Param], roots: list[Var],
                      boundary: set[int], diags: list[Diagnostic]) -> tuple[list[BlockCode], list[State], list[Param]]:
    """Block reduction: keep only the code that can affect what the program shows.

    Liveness is the least fixed point of these rules (docs/ir.md, "Dead code"):

    * the **roots** are live: the vars of the program's outports (a component's outports), of its
      logged signals, and of the inports and outports of every component inside the model (a
      component's interface is kept whole);
    * the op that defines a live var is live, and so is every var it reads;
    * a state that a live op reads (a ``state`` op) is live, and so is every ``update`` or
      ``derivative`` op of a live state (and the vars they read).

    Every other op is removed: a pure op whose value nothing live reads, and the update and
    derivative ops of a state nothing live reads (an unobservable state). A block left with no
    live op and no live output is removed from the program (with its states and calibration
    parameters) and reported as a Diagnostic naming it, as Simulink's block reduction does. The
    program's inports (and every ``boundary`` block: inports, outports) are never removed: the
    interface of a component keeps every inport even if nothing reads it."""
    defining: dict[int, Op] = {}
    writers: dict[int, list[Op]] = {}
    for code in codes:
        for op in code.output_ops + code.update_ops + code.derivative_ops:
            if op.dst is not None:
                defining[op.dst.id] = op
            if op.kind in ("update", "derivative"):
                writers.setdefault(op.attrs["state"].id, []).append(op)
    live_vars: set[int] = set()
    live_states: set[int] = set()
    live_ops: set[int] = set()
    work: list[Var] = list(roots)
    for code in codes:
        if id(code) in boundary:
            work.extend(op.dst for op in code.output_ops if op.dst is not None)

    def mark(op: Op) -> None:
        if id(op) not in live_ops:
            live_ops.add(id(op))
            work.extend(op.args)

    while work:
        v = work.pop()
        if v.id in live_vars:
            continue
        live_vars.add(v.id)
        op = defining.get(v.id)
        if op is None:
            continue
        mark(op)
        if op.kind == "state" and op.attrs["state"].id not in live_states:
            live_states.add(op.attrs["state"].id)
            for w in writers.get(op.attrs["state"].id, []):
                mark(w)
    kept: list[BlockCode] = []
    dead_paths: set[str] = set()
    for code in codes:
        ops = [op for op in code.output_ops + code.update_ops + code.derivative_ops if id(op) in live_ops]
        if id(code) not in boundary and not ops and not any(v.id in live_vars for v in code.outputs.values()):
            dead_paths.add(code.path)
            diags.append(Diagnostic(code.path, DEAD_BLOCK_MESSAGE))
            continue
        code.output_ops = [op for op in code.output_ops if id(op) in live_ops]
        code.update_ops = [op for op in code.update_ops if id(op) in live_ops]
        code.derivative_ops = [op for op in code.derivative_ops if id(op) in live_ops]
        kept.append(code)
    return (kept, [s for s in states if s.id in live_states],
            [p for p in params if p.origin not in dead_paths])


def _logged_signals(root: Diagram, fl: _Flattener, outvars: dict[tuple[int, str], Var]) -> list[Signal]:
    found: list[Signal] = []
    names: set[str] = set()

    def visit(d: Diagram) -> None:
        by_name = {nm: key for key, nm in d.signal_names.items()}
        blocks = {id(c): c for c in d.children.values()}
        for entry, name, unit in d.logged:
            if isinstance(entry, str):
                if entry not in by_name:
                    raise DiagramError(f"no signal named {entry!r} to log", d.path)
                bid, port = by_name[entry]
                ref = PortRef(blocks[bid], port, True)
                sig_name = name or entry
            else:
                ref = entry
                sig_name = name or d.signal_names.get((id(ref.block), ref.name)) or \
                    f"{ref.block.name}_{ref.name}"
            leaf, port = fl.resolve_output(ref.block, ref.name)
            if sig_name in names:
                raise DiagramError(f"two logged signals are named {sig_name!r}", d.path)
            names.add(sig_name)
            port_unit = next((p.unit for p in ref.block.outputs if p.name == ref.name), None)
            found.append(Signal(sig_name, outvars[(id(leaf), port)], unit or port_unit, f"{leaf.path}.{port}"))
        for c in d.children.values():
            if isinstance(c, Diagram):
                visit(c)

    visit(root)
    return found


# ===================================================================== component interface
@dataclass(frozen=True)
class InterfaceSignal:
    name: str
    type: DataType
    unit: str | None


@dataclass(frozen=True)
class ComponentInterface:
    """What an ECU integrator sees of a component: its rate(s), typed inports and outports, and
    its calibration parameters (the tunable struct in C), as the component compiles alone."""

    name: str
    path: str
    period: float
    offset: float
    rates: tuple[SampleTime, ...]
    inports: tuple[InterfaceSignal, ...]
    outports: tuple[InterfaceSignal, ...]
    calibrations: tuple[Param, ...]
    program: Program


def component_interface(comp: Component, mode: str = "fixed") -> ComponentInterface:
    """Compile ``comp`` on its own (its inports become inputs) and describe its interface."""
    if not isinstance(comp, Component):
        raise DiagramError("component_interface needs a Component", getattr(comp, "path", None))
    p = compile_model(comp, mode)
    return ComponentInterface(
        comp.name, comp.path, comp.sample_time.period, comp.sample_time.offset, tuple(p.rates),
        tuple(InterfaceSignal(n, v.type, u) for n, v, u in p.inputs),
        tuple(InterfaceSignal(n, v.type, u) for n, v, u in p.outputs),
        tuple(p.params), p)
