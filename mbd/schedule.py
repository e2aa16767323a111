"""The tick plan: the scheduling facts of a :class:`~mbd.compiler.Program`, computed once, in no
backend's language.

Every backend prints this plan and re-derives none of it: the Python backend
(``mbd.pybackend.compile_simulation`` and ``compile_component_step``), the C component printer
(``codegen.cprint.print_component``) and the accelerated closed loop
(``codegen.closedloop.print_closed_loop``). The tick procedure it describes is the one of
``docs/simulation.md``; ``docs/ir.md`` ("The tick plan") says the same in prose.

API
===

``tick_plan(p, external=()) -> TickPlan``
    The plan of program ``p``, with the components whose paths are in ``external`` implemented
    outside the program (their compiled C in SIL): their blocks, except their boundary inports,
    are replaced by one :class:`ExternalCall` each. A pure function of ``p`` (no cache: a program
    can be changed in place, e.g. by writing calibration values into its ``param`` ops).
    Raises :class:`~mbd.errors.SimulationError` for an ``external`` path that is no component of
    ``p``, for a logged signal computed inside an external component (log its outports), and for a
    continuous state without a derivative.

``TickPlan`` (frozen), with ``k`` the base-tick count (time ``k * p.base_tick``):

* ``program``, ``external``: what it was computed from;
* ``guards``: one :class:`RateGuard` per discrete rate, ``guards[i].rate == i``: rate ``i`` hits
  at tick ``k`` iff ``k >= offset and (k - offset) % period == 0`` (:meth:`RateGuard.hits`),
  period and offset in base ticks, exact;
* ``constant``: the :class:`BlockStep` of every constant-rate block that is not replaced, in
  sorted order: computed once, before the first tick;
* ``outputs``: phase 1 of a tick, in sorted (execution) order: a :class:`BlockStep` (its
  outputs) for every block that is neither constant nor replaced, at its rate (a discrete one runs
  only when its guard hits), and one :class:`ExternalCall` per external component, right after
  its last block in sorted order (the place of its last replaced block; for a component that is
  only wiring, replacing no block, its last boundary inport);
* ``updates``: phase 2, one :class:`UpdateGroup` per discrete rate that has update code, fastest
  first; a group runs when its rate's guard hits;
* ``continuous``: phase 3, the :class:`ContinuousPhase` (RK4 over the tick, discrete outputs
  held), or ``None`` without continuous states;
* ``hoisted``: the loop-invariant ops, in program order (every ``const`` and ``param`` op of every
  block that is not replaced, except the pinned ones): a simulation may compute them once before
  the first tick; :meth:`TickPlan.is_hoisted` tests one;
* ``pinned``: the var ids of the outputs of blocks at a rate with an offset (they read 0 until the
  first hit) and every held ``const`` or ``param`` value (another rate reads the copy made at the
  value's own hits, 0 before the first: a slow discrete constant read through a rate transition;
  a constant-rate block's value is there before the first tick): they are neither
  hoisted nor known constants, even if their op is a ``const`` or ``param``;
* ``computed_at``: var id -> the :class:`~mbd.compiler.Rate` of the block whose output or update
  code defines it (derivative code excluded);
* ``invariant``: the var ids of ``input`` and ``param`` ops, except the ``param`` outputs of a block
  at an offset rate (0 until its first hit): they read the same at every rate of a tick, so they
  are never held;
* ``held``: the vars read by code at another rate than the one computing them (state reads
  included: a faster rate's update may have run since), each once, in order of first read; a
  backend that runs each rate's step on its own (a component's step functions) keeps them between
  rates; :meth:`TickPlan.reads_held` says whether code at ``rate`` reads ``v``'s held copy;
* ``invariant_reads``: per discrete rate ``i``, the ops of ``invariant`` values of the blocks at
  other rates, program order: what rate ``i``'s step function reads itself when it runs alone;
* ``rate_outputs``: per discrete rate ``i``, the program outputs ``(name, var)`` that rate ``i``'s
  step writes: those whose var is computed at rate ``i``;
* :meth:`TickPlan.outputs_of_rate` ``(i)``: the output-phase :class:`BlockStep` s at rate ``i``;
  :meth:`TickPlan.update_group` ``(i)``: rate ``i``'s :class:`UpdateGroup` or ``None``.

``BlockStep(path, rate, ops, loop_ops)``: the ops one block contributes to a phase, in order;
``loop_ops`` leaves the hoisted ones out (for a backend that computed them before the loop).
In an :class:`UpdateGroup` the ``update`` ops are not among them: they are the group's commits.

``ExternalCall(component, rates, inports, outports)``: at this point of the output phase, for
each rate index in ``rates`` (the rates of the component's live blocks, fastest first) whose guard
hits, call the component's step of that rate with the values of ``inports`` (``(name, var)``,
``ComponentIO`` order); ``outports[j]`` lists the ``(name, var)`` that the step of ``rates[j]``
writes. (A component compiled alone can have a step function for a rate whose blocks are all
dead: it does nothing and is not called.)

``UpdateGroup(rate, steps, commits, snapshots)``: the update code of the blocks at ``rate``
(``steps``), then the state writes (``commits``: :class:`Commit` ``(state, value, snapshot)``, in
program order). State writes take effect together: every commit reads the values of before the
group's first write. A commit whose value is the current value of a state this group also writes
(a delay line shifting, ``x2 := x1``) has ``snapshot`` set to that state: a backend that reads
states in place must copy each state of ``snapshots`` (in first-use order) before the first write
and read the copy. (A backend whose state reads already copy the value, as the Python backend's
``v = s`` and the accelerated C loop's locals do, meets this by construction; the C component
printer reads states in place and prints the snapshots. No commit reads a state of another
group: a discrete update reads vars of its own rate, or of a slower rate through a delayed
``RateTransition`` at the faster rate, whose group runs first; continuous states change only in
phase 3.)

``ContinuousPhase(states, derivatives, slice, stages, stage_vars)``: ``derivatives[j]`` is the
var of ``d states[j] / dt``; ``slice`` the ops (continuous outputs, then derivative code) that
the derivatives depend on, in order (what a derivative evaluation re-evaluates); ``stages`` the
four :class:`RK4Stage` ``(number, time, ops)``: stage ``number`` evaluates ``ops`` at time
``t + time * h`` (``time`` 0, 1/2, 1/2, 1; ``h`` the base tick) with the states
``x, x + h/2 d1, x + h/2 d2, x + h d3``; stage 1 reuses the tick's outputs and evaluates only the
derivative code; then ``x := x + h/6 (d1 + 2 (d2 + d3) + d4)``. ``stage_vars`` are the var ids
that take a value of their own in every stage (the slice's results, except a ``time`` op with
``major``: it reads the tick's time in every stage, docs/simulation.md).

``derivative_values(cont_blocks, cstates)`` and ``derivative_slice(cont_blocks, derivatives)`` are the two steps of the continuous phase, public for tests.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from types import MappingProxyType

from mbd.compiler import BlockCode, BlockRole, Program, Rate
from mbd.errors import SimulationError
from mbd.ir import Op, State, Var, reads_major_time

__all__ = ["BlockStep", "Commit", "ContinuousPhase", "ExternalCall", "RK4Stage", "RateGuard", "TickPlan",
           "UpdateGroup", "derivative_slice", "derivative_values", "tick_plan"]

#: op kinds whose value is the same at every tick: computed once, before the loop
_LOOP_INVARIANT_KINDS = frozenset({"const", "param"})
#: op kinds whose value is the same at every rate of one tick
_RATE_INVARIANT_KINDS = frozenset({"input", "param"})


@dataclass(frozen=True)
class RateGuard:
    """Discrete rate ``rate`` hits at base tick ``k`` iff ``k >= offset`` and
    ``(k - offset) % period == 0`` (both in base ticks)."""

    rate: int
    period: int
    offset: int

    def hits(self, k: int) -> bool:
        return k >= self.offset and (k - self.offset) % self.period == 0


@dataclass(frozen=True)
class BlockStep:
    """The ops one block contributes to a phase; ``loop_ops`` without the hoisted ones."""

    path: str
    rate: Rate
    ops: tuple[Op, ...]
    loop_ops: tuple[Op, ...]


@dataclass(frozen=True)
class ExternalCall:
    """An external component's step functions, called at this point of the output phase."""

    component: str
    rates: tuple[int, ...]
    inports: tuple[tuple[str, Var], ...]
    outports: tuple[tuple[tuple[str, Var], ...], ...]


@dataclass(frozen=True)
class Commit:
    """``state := value`` at the end of the group; ``snapshot``: the value is that state's value
    before the group's first write (read its copy)."""

    state: State
    value: Var
    snapshot: State | None


@dataclass(frozen=True)
class UpdateGroup:
    rate: int
    steps: tuple[BlockStep, ...]
    commits: tuple[Commit, ...]
    snapshots: tuple[State, ...]


@dataclass(frozen=True)
class RK4Stage:
    number: int
    time: Fraction
    ops: tuple[Op, ...]


@dataclass(frozen=True)
class ContinuousPhase:
    states: tuple[State, ...]
    derivatives: tuple[Var, ...]
    slice: tuple[Op, ...]
    stages: tuple[RK4Stage, ...]
    stage_vars: frozenset[int]


@dataclass(frozen=True, eq=False)
class TickPlan:
    """The tick plan of a program (see the module docstring for every field)."""

    program: Program
    external: frozenset[str]
    guards: tuple[RateGuard, ...]
    constant: tuple[BlockStep, ...]
    outputs: tuple[BlockStep | ExternalCall, ...]
    updates: tuple[UpdateGroup, ...]
    continuous: ContinuousPhase | None
    hoisted: tuple[Op, ...]
    pinned: frozenset[int]
    computed_at: Mapping[int, Rate]
    invariant: frozenset[int]
    held: tuple[Var, ...]
    invariant_reads: tuple[tuple[Op, ...], ...]
    rate_outputs: tuple[tuple[tuple[str, Var], ...], ...]
    _hoisted_ops: frozenset[int] = field(init=False, repr=False)
    _held_vars: frozenset[int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # lookup sets, derived from the fields once (the dataclass is frozen)
        object.__setattr__(self, "_hoisted_ops", frozenset(id(op) for op in self.hoisted))
        object.__setattr__(self, "_held_vars", frozenset(v.id for v in self.held))

    def is_hoisted(self, op: Op) -> bool:
        """True for an op of :attr:`hoisted` (computed once, before the first tick)."""
        return id(op) in self._hoisted_ops

    def reads_held(self, v: Var, rate: Rate) -> bool:
        """True if code at ``rate`` reads ``v`` from its held copy: ``v`` is held and computed at
        another rate."""
        return v.id in self._held_vars and self.computed_at.get(v.id) != rate

    def outputs_of_rate(self, rate: int) -> tuple[BlockStep, ...]:
        """The output-phase block steps at discrete rate ``rate``, in sorted order."""
        r = Rate.discrete(rate)
        return tuple(s for s in self.outputs if isinstance(s, BlockStep) and s.rate == r)

    def update_group(self, rate: int) -> UpdateGroup | None:
        """Discrete rate ``rate``'s update group, or None if it has no update code."""
        return next((g for g in self.updates if g.rate == rate), None)


def derivative_values(cont_blocks: Iterable[BlockCode], cstates: Iterable[State]) -> dict[int, Var]:
    """State id -> the var of its derivative; a :class:`SimulationError` names a continuous state
    that has none."""
    deriv_of = {op.attrs["state"].id: op.args[0] for c in cont_blocks for op in c.derivative_ops
                if op.kind == "derivative"}
    missing = [s for s in cstates if s.id not in deriv_of]
    if missing:
        raise SimulationError(f"{missing[0].origin}: continuous state {missing[0].name!r} has no derivative")
    return deriv_of


def derivative_slice(cont_blocks: Iterable[BlockCode], deriv_of: Mapping[int, Var]) -> list[Op]:
    """The continuous ops (outputs, then derivative code) that the derivatives depend on, in
    order: a stage re-evaluates only what feeds a derivative. ``const`` and ``param`` ops are
    left out: they are all hoisted (pinning is for discrete rates with an offset)."""
    blocks = list(cont_blocks)

    def loop_op(op: Op) -> bool:
        return op.dst is not None and op.kind not in _LOOP_INVARIANT_KINDS
    ops = [op for c in blocks for op in c.output_ops if loop_op(op)]
    ops += [op for c in blocks for op in c.derivative_ops if loop_op(op)]
    needed = {v.id for v in deriv_of.values()}
    kept: list[Op] = []
    for op in reversed(ops):
        assert op.dst is not None
        if op.dst.id in needed:
            kept.append(op)
            needed.update(a.id for a in op.args)
    kept.reverse()
    return kept


def tick_plan(p: Program, external: Iterable[str] = ()) -> TickPlan:
    """The tick plan of ``p`` with the components ``external`` implemented outside it."""
    ext = frozenset(external)
    for path in sorted(ext):
        if path not in p.component_io:
            raise SimulationError(f"no component {path!r} to replace; components: {', '.join(p.component_io)}")
    replaced = {id(c) for c in p.blocks if c.component in ext and c.role is not BlockRole.BOUNDARY_INPORT}
    inside = {op.dst.id for c in p.blocks if id(c) in replaced for op in c.output_ops if op.dst is not None}
    outport_vars = {v.id for path in ext for _, v in p.component_io[path].outports}
    for sig in p.signals:
        if sig.var.id in inside and sig.var.id not in outport_vars:
            raise SimulationError(f"signal {sig.name!r} ({sig.source}) is inside a component implemented "
                                  "outside the simulator; log its outports instead")

    guards = tuple(RateGuard(i, *p.rate_ticks(r)) for i, r in enumerate(p.rates))
    offset_outputs = frozenset(v.id for c in p.blocks if c.rate.is_discrete and c.rate.index is not None
                               and guards[c.rate.index].offset > 0 for v in c.outputs.values())

    # ---- which rate computes each value; what another rate reads is held
    computed_at: dict[int, Rate] = {}
    invariant: set[int] = set()
    for c in p.blocks:
        for op in c.output_ops + c.update_ops:
            if op.dst is not None:
                computed_at[op.dst.id] = c.rate
                # a calibration read at an offset rate is 0 until that rate's first hit, so it is
                # not the same at every rate of a tick
                if op.kind in _RATE_INVARIANT_KINDS and op.dst.id not in offset_outputs:
                    invariant.add(op.dst.id)
    held: dict[int, Var] = {}
    for c in p.blocks:
        for op in c.output_ops + c.update_ops:
            for a in op.args:
                if a.id in computed_at and computed_at[a.id] != c.rate and a.id not in invariant:
                    held.setdefault(a.id, a)
    # A constant another rate reads is that rate's copy of it, made at the constant's own hits
    # (a faster rate at a common hit runs first and reads the copy of the previous hit: 0 at
    # tick 0): pinned like the outputs of an offset rate, so no simulation computes it early.
    loop_invariant = {op.dst.id for c in p.blocks for op in c.output_ops + c.update_ops
                      if op.kind in _LOOP_INVARIANT_KINDS and op.dst is not None}
    pinned = offset_outputs | frozenset(i for i in held if i in loop_invariant and computed_at[i].is_discrete)
    hoisted = tuple(op for c in p.blocks if id(c) not in replaced
                    for op in c.output_ops + c.update_ops + c.derivative_ops
                    if op.kind in _LOOP_INVARIANT_KINDS and op.dst is not None and op.dst.id not in pinned)
    hoisted_ids = {id(op) for op in hoisted}

    def step(c: BlockCode, ops: list[Op]) -> BlockStep:
        return BlockStep(c.path, c.rate, tuple(ops), tuple(op for op in ops if id(op) not in hoisted_ids))

    # ---- phase 1: outputs in sorted order, one call per external component after its last block.
    # A component runs as a unit (docs/simulation.md, "Order"): its boundary inports, which stay
    # in the program, come before its other blocks and no outside reader of its outputs comes
    # before its last block, so that is where its step functions are called -- also for a
    # component that is only wiring, whose blocks are all boundary inports.
    timed = [c for c in p.blocks if not c.rate.is_constant]
    last_of = {c.component: j for j, c in enumerate(timed) if c.component in ext}
    outputs: list[BlockStep | ExternalCall] = []
    for j, c in enumerate(timed):
        if id(c) not in replaced:
            outputs.append(step(c, c.output_ops))
        if c.component in ext and last_of[c.component] == j:
            outputs.append(_external_call(p, c.component, computed_at))

    # ---- phase 2: discrete updates per rate; state writes take effect together
    state_read: dict[int, State] = {op.dst.id: op.attrs["state"] for c in p.blocks
                                    for op in c.output_ops + c.update_ops + c.derivative_ops
                                    if op.kind == "state" and op.dst is not None}
    updates: list[UpdateGroup] = []
    for ri in range(len(p.rates)):
        group = [c for c in p.blocks if c.rate == Rate.discrete(ri) and c.update_ops and id(c) not in replaced]
        if not group:
            continue
        writes = [op for c in group for op in c.update_ops if op.kind == "update"]
        targets = {op.attrs["state"].id for op in writes}
        commits: list[Commit] = []
        for op in writes:
            src = state_read.get(op.args[0].id)
            commits.append(Commit(op.attrs["state"], op.args[0], src if src is not None and src.id in targets else None))
        snapshots = tuple(dict.fromkeys(c.snapshot for c in commits if c.snapshot is not None))
        updates.append(UpdateGroup(ri, tuple(step(c, [op for op in c.update_ops if op.kind != "update"])
                                             for c in group), tuple(commits), snapshots))

    # ---- per rate, for step functions run alone
    invariant_reads = tuple(tuple(op for c in p.blocks if c.rate != Rate.discrete(ri)
                                  for op in c.output_ops + c.update_ops
                                  if op.dst is not None and op.dst.id in invariant)
                            for ri in range(len(p.rates)))
    rate_outputs = tuple(tuple((n, v) for n, v, _ in p.outputs
                               if computed_at.get(v.id, Rate.discrete(ri)) == Rate.discrete(ri))
                         for ri in range(len(p.rates)))

    return TickPlan(p, ext, guards, tuple(step(c, c.output_ops) for c in p.blocks
                                         if c.rate.is_constant and id(c) not in replaced),
                    tuple(outputs), tuple(updates), _continuous_phase(p), hoisted, pinned,
                    MappingProxyType(computed_at), frozenset(invariant), tuple(held.values()),
                    invariant_reads, rate_outputs)


def _external_call(p: Program, path: str, computed_at: Mapping[int, Rate]) -> ExternalCall:
    io = p.component_io[path]
    rates = sorted({c.rate.index for c in p.blocks
                    if c.component == path and c.rate.is_discrete and c.rate.index is not None})
    outports = tuple(tuple((n, v) for n, v in io.outports if computed_at.get(v.id) == Rate.discrete(ri))
                     for ri in rates)
    return ExternalCall(path, tuple(rates), io.inports, outports)


def _continuous_phase(p: Program) -> ContinuousPhase | None:
    cstates = p.continuous_states
    if not cstates:
        return None
    cont_blocks = [c for c in p.blocks if c.rate.is_continuous]
    deriv_of = derivative_values(cont_blocks, cstates)
    sliced = tuple(derivative_slice(cont_blocks, deriv_of))
    derivative_code = {id(op) for c in cont_blocks for op in c.derivative_ops}
    first = tuple(op for op in sliced if id(op) in derivative_code)
    half = Fraction(1, 2)
    stages = (RK4Stage(1, Fraction(0), first), RK4Stage(2, half, sliced), RK4Stage(3, half, sliced),
              RK4Stage(4, Fraction(1), sliced))
    stage_vars = frozenset(op.dst.id for op in sliced if op.dst is not None and not reads_major_time(op))
    return ContinuousPhase(tuple(cstates), tuple(deriv_of[s.id] for s in cstates), sliced, stages, stage_vars)
