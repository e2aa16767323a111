"""The tick plan (mbd.schedule), checked on small hand-drawn diagrams.

Every expectation below is derived from the diagram and the tick procedure of
docs/simulation.md by hand (which block runs at which rate, which state a delay line shifts,
which value crosses a rate), never read back from the plan itself."""
from __future__ import annotations

from fractions import Fraction

import pytest

from mbd.blocks import (Constant, Delay, Gain, Integrator, RateTransition, Sine, Sum, UnitDelay)
from mbd.compiler import BlockRole, Rate, RateKind, compile_model, component_interface
from mbd.diagram import Component, Diagram
from mbd.errors import SimulationError
from mbd.ir import Var
from mbd.schedule import BlockStep, ExternalCall, tick_plan
from models import cruise_control as cc

Q = "sfix16_En8"


def _ops_of(plan_steps, path):
    return next(s for s in plan_steps if isinstance(s, BlockStep) and s.path == path)


def _var_of(p, path, port="y") -> Var:
    return next(c.outputs[port] for c in p.blocks if c.path == path)


# ===================================================================== Rate and BlockCode
def test_a_rate_is_a_small_type():
    assert Rate.discrete(2) == Rate(RateKind.DISCRETE, 2) and Rate.discrete(2) != Rate.discrete(1)
    assert Rate.constant().is_constant and Rate.continuous().is_continuous and Rate.discrete(0).is_discrete
    assert [str(r) for r in (Rate.constant(), Rate.continuous(), Rate.discrete(1))] == \
        ["constant", "continuous", "rate 1"]
    for bad in (lambda: Rate(RateKind.DISCRETE), lambda: Rate(RateKind.CONSTANT, 0),
                lambda: Rate.discrete(-1), lambda: Rate.discrete(True)):
        with pytest.raises(ValueError):
            bad()


def test_block_code_carries_a_role_and_a_kind_not_the_block():
    model = cc.closed_loop()
    p = compile_model(model, "fixed", solver_step=cc.DT)
    by_path = {c.path: c for c in p.blocks}
    assert not hasattr(by_path["cruise/cruise_ctrl/pi"], "block")
    # the component's inports stay boundary inports (a conversion to the interface type)
    assert by_path["cruise/cruise_ctrl/v"].role is BlockRole.BOUNDARY_INPORT
    assert by_path["cruise/cruise_ctrl/v"].kind == "Inport"
    assert by_path["cruise/cruise_ctrl/pi"].role is BlockRole.ORDINARY
    assert by_path["cruise/cruise_ctrl/pi"].kind == "DiscretePID"
    alone = component_interface(cc.cruise_controller()).program
    roles = {c.path.rsplit("/", 1)[-1]: c.role for c in alone.blocks}
    assert roles["v"] is BlockRole.ROOT_INPORT and roles["u"] is BlockRole.ROOT_OUTPORT


# ===================================================================== phases and guards
def _two_rate_model() -> Diagram:
    """10 ms: g (Gain of a Sine, sampled); 30 ms offset 10 ms: d (UnitDelay of g through a
    RateTransition); continuous: the integrator of d; a constant k into a Sum at 10 ms."""
    m = Diagram("m")
    sine = m.add(Sine(1.0, 1.0), "sine")
    g = m.add(Gain(2.0, sample_time=0.01), "g")
    k = m.add(Constant(0.5), "k")
    s = m.add(Sum("++", sample_time=0.01), "s")
    rt = m.add(RateTransition((0.03, 0.01)), "rt")
    d = m.add(UnitDelay(0.0, sample_time=(0.03, 0.01)), "d")
    x = m.add(Integrator(), "x")
    m.connect(sine, g)
    m.connect(g, s.inp.u1)
    m.connect(k, s.inp.u2)
    m.connect(s, rt)
    m.connect(rt, d)
    m.connect(d, x)
    m.log(x.out.y, name="x")
    m.log(s.out.y, name="s")
    return m


def test_rate_guards_are_period_and_offset_in_base_ticks():
    p = compile_model(_two_rate_model(), "float", solver_step=0.01)
    plan = tick_plan(p)
    # base tick 10 ms: the 10 ms rate hits every tick, the 30 ms one at ticks 1, 4, 7, ...
    assert [(g.rate, g.period, g.offset) for g in plan.guards] == [(0, 1, 0), (1, 3, 1)]
    assert [k for k in range(10) if plan.guards[1].hits(k)] == [1, 4, 7]
    assert all(plan.guards[0].hits(k) for k in range(5))


def test_phases_follow_the_sorted_order_and_the_rates():
    p = compile_model(_two_rate_model(), "float", solver_step=0.01)
    plan = tick_plan(p)
    assert [s.path for s in plan.constant] == ["m/k"]
    steps = [s for s in plan.outputs if isinstance(s, BlockStep)]
    assert len(steps) == len(plan.outputs)  # no external component
    order = [s.path for s in steps]
    # every non-constant block, each after the blocks it reads directly
    assert sorted(order) == ["m/d", "m/g", "m/rt", "m/s", "m/sine", "m/x"]
    assert order.index("m/sine") < order.index("m/g") < order.index("m/s") < order.index("m/rt")
    rate = {s.path: s.rate for s in steps}
    assert rate == {"m/sine": Rate.continuous(), "m/g": Rate.discrete(0), "m/s": Rate.discrete(0),
                    "m/rt": Rate.discrete(1), "m/d": Rate.discrete(1), "m/x": Rate.continuous()}
    # one update group: the 30 ms UnitDelay's
    assert [(g.rate, [s.path for s in g.steps]) for g in plan.updates] == [(1, ["m/d"])]
    assert plan.update_group(0) is None and plan.update_group(1) is plan.updates[0]
    (commit,) = plan.updates[0].commits
    assert commit.state.origin == "m/d" and commit.value == _var_of(p, "m/rt") and commit.snapshot is None
    assert [s.path for s in plan.outputs_of_rate(1)] == [o for o in order if o in ("m/rt", "m/d")]


def test_hoisted_and_pinned():
    p = compile_model(_two_rate_model(), "float", solver_step=0.01)
    plan = tick_plan(p)
    # the Gain's factor, the Sine's amplitude and frequency and the Constant are loop invariant;
    # the outputs of the 30 ms blocks (offset 10 ms) read 0 until tick 1, so they are pinned
    assert plan.pinned == {_var_of(p, "m/rt").id, _var_of(p, "m/d").id}
    assert {op.origin for op in plan.hoisted} == {"m/g", "m/k", "m/sine"}
    assert all(op.kind in ("const", "param") for op in plan.hoisted)
    k = _ops_of(plan.constant, "m/k")
    assert k.ops and not k.loop_ops  # its only op is hoisted
    g = _ops_of(plan.outputs, "m/g")
    assert [op.kind for op in g.loop_ops] == [op.kind for op in g.ops if op.kind != "const"]
    assert all(plan.is_hoisted(op) == (op in plan.hoisted) for s in plan.outputs for op in s.ops)


def test_a_pinned_constant_is_not_hoisted():
    m = Diagram("pin")
    c = m.add(Constant(3.0, sample_time=(0.02, 0.01)), "c")
    m.log(c.out.y, name="c")
    p = compile_model(m, "float")
    plan = tick_plan(p)
    v = _var_of(p, "pin/c")
    assert v.id in plan.pinned and not plan.hoisted
    assert [op.dst for op in _ops_of(plan.outputs, "pin/c").loop_ops] == [v]


# ===================================================================== state writes take effect together
def test_a_delay_line_commits_from_snapshots():
    """Delay(n=3): x1 := u, x2 := x1, x3 := x2 (docs of Delay). x2's and x3's new values are the
    old x1 and x2, which the same group overwrites: both are read from snapshots."""
    c = Component("dl", 0.01)
    u = c.inport("u", Q)
    y = c.outport("y", Q)
    d = c.add(Delay(3, dtype=Q), "d")
    c.connect(u, d)
    c.connect(d, y)
    p = component_interface(c).program
    plan = tick_plan(p)
    (group,) = plan.updates
    x = {s.name: s for s in p.states}
    assert [(cm.state.name, cm.snapshot.name if cm.snapshot else None) for cm in group.commits] == \
        [("x1", None), ("x2", "x1"), ("x3", "x2")]
    assert group.snapshots == (x["x1"], x["x2"])
    # x1's new value is the inport's (converted) value, not a state
    assert group.commits[0].value == next(v for n, v, _ in p.inputs if n == "u")


def test_two_delays_in_series_snapshot_the_first():
    c = Component("two", 0.01)
    u = c.inport("u", Q)
    y = c.outport("y", Q)
    d1 = c.add(UnitDelay(dtype=Q), "d1")
    d2 = c.add(UnitDelay(dtype=Q), "d2")
    c.connect(u, d1)
    c.connect(d1, d2)
    c.connect(d2, y)
    p = component_interface(c).program
    (group,) = tick_plan(p).updates
    snap = {cm.state.origin: cm.snapshot.origin if cm.snapshot else None for cm in group.commits}
    assert snap == {"two/d1": None, "two/d2": "two/d1"}


def test_a_continuous_state_read_by_an_update_needs_no_snapshot():
    """A UnitDelay sampling an integrator commits the integrator's state, which no discrete
    update writes (continuous states change only in phase 3)."""
    m = Diagram("cs")
    x = m.add(Integrator(1.0), "x")
    d = m.add(UnitDelay(sample_time=0.1), "d")
    m.connect(m.add(Constant(1.0), "one"), x)
    m.connect(x, d)
    m.log(d.out.y, name="d")
    p = compile_model(m, "float", solver_step=0.1)
    (group,) = tick_plan(p).updates
    (commit,) = group.commits
    assert commit.state.origin == "cs/d" and commit.value == _var_of(p, "cs/x")
    assert commit.snapshot is None and group.snapshots == ()


# ===================================================================== held values
def _two_rates() -> Component:
    """10 ms: e = r - y, g1 = 0.5 e; 20 ms: g2 = 1.5 (down(g1)), slow UnitDelay of g2; 10 ms:
    up(slow delay), fast UnitDelay, out = up + fast delay."""
    c = Component("mr", 0.01)
    r = c.inport("r", Q)
    y = c.inport("y", Q)
    u = c.outport("u", Q)
    e = c.add(Sum("+-", dtype=Q), "err")
    g1 = c.add(Gain(0.5), "g1")
    down = c.add(RateTransition(0.02), "down")
    g2 = c.add(Gain(1.5, sample_time=0.02), "g2")
    slow = c.add(UnitDelay(0.25, sample_time=0.02), "slow")
    up = c.add(RateTransition(), "up")
    fast = c.add(UnitDelay(-0.5), "fast")
    out = c.add(Sum("++", dtype=Q), "out")
    c.connect(r, e.inp.u1)
    c.connect(y, e.inp.u2)
    c.connect(e, g1)
    c.connect(g1, down)
    c.connect(down, g2)
    c.connect(g2, slow)
    c.connect(slow, up)
    c.connect(up, out.inp.u1)
    c.connect(e, fast)
    c.connect(fast, out.inp.u2)
    c.connect(out, u)
    return c


def test_values_crossing_rates_are_held():
    p = component_interface(_two_rates()).program
    plan = tick_plan(p)
    assert [str(r) for r in p.rates] == ["discrete(0.01 s)", "discrete(0.02 s)"]
    fast, slow = Rate.discrete(0), Rate.discrete(1)
    # the 20 ms RateTransition reads g1 (10 ms); the 10 ms one reads the slow delay's state
    # read (20 ms); nothing else crosses
    g1, slow_y = _var_of(p, "mr/g1"), _var_of(p, "mr/slow")
    assert set(plan.held) == {g1, slow_y}
    assert plan.computed_at[g1.id] == fast and plan.computed_at[slow_y.id] == slow
    assert plan.reads_held(g1, slow) and not plan.reads_held(g1, fast)
    assert plan.reads_held(slow_y, fast) and not plan.reads_held(slow_y, slow)
    # the inports are read the same at every rate: never held
    assert all(v.id in plan.invariant and v not in plan.held for _, v, _ in p.inputs)
    # the outport is computed at 10 ms: only that step writes it
    assert [[n for n, _ in outs] for outs in plan.rate_outputs] == [["u"], []]
    # run alone, the 20 ms step reads the two inports (their blocks are at 10 ms) itself; the
    # 10 ms step has nothing to read from a 20 ms block (the Gains' factors are no calibrations)
    assert [[op.kind for op in ops] for ops in plan.invariant_reads] == [[], ["input", "input"]]


def test_invariant_reads_are_the_inputs_and_calibrations_of_other_rates():
    c = Component("inv", 0.01)
    a = c.inport("a", Q)
    o1 = c.outport("o1", Q)
    o2 = c.outport("o2", Q)
    k = c.add(Gain(2.0, dtype=Q, tunable=True), "k")
    down = c.add(RateTransition(0.02), "down")
    g = c.add(Gain(0.5, sample_time=0.02, dtype=Q), "g")
    up = c.add(RateTransition(), "up")
    c.connect(a, k)
    c.connect(k, o1)
    c.connect(a, down)
    c.connect(down, g)
    c.connect(g, up)
    c.connect(up, o2)
    p = component_interface(c).program
    plan = tick_plan(p)
    inport = next(v for n, v, _ in p.inputs if n == "a")
    # run alone, the 20 ms step reads the inport and k's calibration (both 10 ms blocks) itself;
    # the 10 ms step reads nothing of a 20 ms block
    assert [(op.kind, op.origin) for op in plan.invariant_reads[1]] == [("input", "inv/a"), ("param", "inv/k")]
    assert plan.invariant_reads[1][0].dst == inport and plan.invariant_reads[0] == ()
    # the outports are at the component's rate (the 20 ms value comes back through "up")
    assert [[n for n, _ in outs] for outs in plan.rate_outputs] == [["o1", "o2"], []]


# ===================================================================== external components
def test_an_external_component_is_one_call_at_its_last_block():
    model = cc.closed_loop()
    p = compile_model(model, "fixed", solver_step=cc.DT)
    path = "cruise/cruise_ctrl"
    plan = tick_plan(p, [path])
    calls = [s for s in plan.outputs if isinstance(s, ExternalCall)]
    assert [c.component for c in calls] == [path]
    (call,) = calls
    inside = [c.path for c in p.blocks if c.component == path]
    # the boundary inports stay (the conversion to the interface type), the rest is the call
    kept = [s.path for s in plan.outputs if isinstance(s, BlockStep) and s.path in inside]
    assert sorted(kept) == ["cruise/cruise_ctrl/v", "cruise/cruise_ctrl/v_ref"]
    timed = [c.path for c in p.blocks if not c.rate.is_constant]
    last = max(timed.index(q) for q in inside if q not in kept)
    position = plan.outputs.index(call)
    before = [s.path for s in plan.outputs[:position] if isinstance(s, BlockStep)]
    assert before == [q for q in timed[:last] if q not in inside or q in kept]
    assert call.rates == (0,)  # the component's 10 ms rate, the model's only discrete rate
    assert [n for n, _ in call.inports] == ["v_ref", "v"]
    assert [[n for n, _ in outs] for outs in call.outports] == [["u"]]
    # its states' updates are not the program's any more
    assert all(not s.path.startswith(path + "/") for g in plan.updates for s in g.steps)
    assert not any(op.origin.startswith(path + "/pi") for op in plan.hoisted)


def test_external_errors_name_the_component_or_signal():
    model = cc.closed_loop()
    p = compile_model(model, "fixed", solver_step=cc.DT)
    with pytest.raises(SimulationError, match="no component 'cruise/nope'"):
        tick_plan(p, ["cruise/nope"])
    model.find("cruise_ctrl").log("e")
    p = compile_model(model, "fixed", solver_step=cc.DT)
    with pytest.raises(SimulationError, match=r"signal 'e' .* is inside a component"):
        tick_plan(p, ["cruise/cruise_ctrl"])


# ===================================================================== continuous phase
def test_rk4_stages_reevaluate_only_what_feeds_a_derivative():
    """x' = -2 x + sine; y = 3 x is logged but feeds no derivative."""
    m = Diagram("ode")
    x = m.add(Integrator(1.0), "x")
    fb = m.add(Gain(-2.0), "fb")
    sine = m.add(Sine(1.0, 1.0), "sine")
    s = m.add(Sum("++"), "s")
    y = m.add(Gain(3.0), "y")
    m.connect(x, fb)
    m.connect(fb, s.inp.u1)
    m.connect(sine, s.inp.u2)
    m.connect(s, x)
    m.connect(x, y)
    m.log(y.out.y, name="y")
    p = compile_model(m, "float", solver_step=0.01)
    cp = tick_plan(p).continuous
    assert cp is not None
    (state,) = cp.states
    assert state.origin == "ode/x" and cp.derivatives == (_var_of(p, "ode/s"),)
    assert [st.time for st in cp.stages] == [Fraction(0), Fraction(1, 2), Fraction(1, 2), Fraction(1)]
    origins = {op.origin for op in cp.slice}
    assert origins >= {"ode/x", "ode/fb", "ode/sine", "ode/s"} and "ode/y" not in origins
    assert all(op.kind not in ("const", "param") for op in cp.slice)
    # stage 1 reuses the tick's outputs: it evaluates only derivative code
    assert all(op in cp.slice for op in cp.stages[0].ops)
    assert {op.origin for op in cp.stages[0].ops} <= {"ode/x"}
    assert cp.stages[1].ops == cp.slice
    assert _var_of(p, "ode/s").id in cp.stage_vars and _var_of(p, "ode/y").id not in cp.stage_vars


def test_a_program_without_continuous_states_has_no_continuous_phase():
    assert tick_plan(component_interface(cc.cruise_controller()).program).continuous is None


def test_a_slow_constant_read_by_a_faster_rate_is_pinned_and_held():
    """A Constant at 20 ms read at 10 ms through a RateTransition: the fast side reads the copy
    made at the constant's hits (0 before the first), so no simulation may compute it early."""
    c = Component("sk", 0.01)
    k = c.add(Constant(1.5, dtype="sfix16_En8", sample_time=0.02), "k")
    rt = c.add(RateTransition(), "rt")
    c.connect(k, rt)
    c.connect(rt, c.outport("y", "sfix16_En8"))
    p = component_interface(c, "fixed").program
    plan = tick_plan(p)
    v = _var_of(p, "sk/k")
    assert v.id in plan.pinned and v in plan.held and not plan.hoisted
