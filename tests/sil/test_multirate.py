"""Multi-rate components through SIL: generated into a temporary ECU folder, built through
``sil.build.build_component(..., model=component)`` (the interface check included) and stepped
against MIL-fixed bit for bit, alone and in a closed loop through the harness.

Regression (defect: "multi-rate components with held values are refused by our own SIL build"):
a value one rate computes and another reads is a ``held_*`` member of the state struct; the
manifest listed it among the typed states, so the check against the model's states found "1 more"
and refused freshly generated code. The manifest now gives every state member a role (``state``
or ``held``): model states are checked against the model, held members against the built struct.

The reference is the Python backend (``mbd.pybackend.compile_component_step`` for a component on its
own, ``mbd.simulate.Simulator`` in MIL-fixed for a closed loop), never the C code's own output."""
from __future__ import annotations

import json
import random
import shutil
from pathlib import Path

import numpy as np
import pytest

from codegen.package import generate_ecu
from codegen.profiles import HOST_X86_64
from mbd.block import seconds_to_fraction
from mbd.blocks import Gain, RateTransition, Sine, Sum, TransferFunction, UnitDelay
from mbd.compiler import component_interface
from mbd.diagram import Component, Diagram
from mbd.errors import SilError
from mbd.pybackend import compile_component_step
from mbd.simulate import Simulator
from codegen.ecu import ECU, ECUComponent
from sil import harness
from sil.build import build_component, check_interface
from sil.compare import compare_bitexact

import support.sil_helpers as _helpers

pytestmark = [pytest.mark.sil, pytest.mark.tools("gcc")]

BASE = 0.01
SPEED = "sfix16_En8"


def two_rates(name: str = "mr2") -> Component:
    """The reported shape: a 10 ms Gain -> RateTransition(0.02) -> 20 ms Gain -> RateTransition()
    back to 10 ms, plus a model state at 20 ms (a UnitDelay) and one at 10 ms."""
    c = Component(name, BASE)
    r = c.inport("r", SPEED)
    y = c.inport("y", SPEED)
    u = c.outport("u", SPEED)
    e = c.add(Sum("+-", dtype=SPEED), "err")
    g1 = c.add(Gain(0.5), "g1")
    down = c.add(RateTransition(0.02), "down")
    g2 = c.add(Gain(1.5, sample_time=0.02), "g2")
    slow_delay = c.add(UnitDelay(0.25, sample_time=0.02), "slow_delay")
    up = c.add(RateTransition(), "up")
    fast_delay = c.add(UnitDelay(-0.5), "fast_delay")
    out = c.add(Sum("++", dtype=SPEED), "out")
    c.connect(r, e.inp.u1)
    c.connect(y, e.inp.u2)
    c.connect(e, g1, down, g2, slow_delay, up)
    c.connect(g1, fast_delay)
    c.connect(up, out.inp.u1)
    c.connect(fast_delay, out.inp.u2)
    c.connect(out, u)
    return c


def three_rates() -> Component:
    """10 ms, 20 ms and 30 ms with an offset of 10 ms; back to 10 ms by hold and, from 20 ms, by a
    delayed (deterministic) transfer."""
    c = Component("mr3", BASE)
    x = c.inport("x", SPEED)
    a = c.outport("a", SPEED)
    b = c.outport("b", SPEED)
    g1 = c.add(Gain(0.75), "g1")
    to20 = c.add(RateTransition(0.02), "to20")
    g20 = c.add(Gain(1.25, sample_time=0.02), "g20")
    d20 = c.add(UnitDelay(1.0, sample_time=0.02), "d20")
    to30 = c.add(RateTransition((0.03, 0.01)), "to30")
    g30 = c.add(Gain(-0.5, sample_time=(0.03, 0.01)), "g30")
    back30 = c.add(RateTransition(), "back30")
    back20 = c.add(RateTransition(delay=True, initial=0.5), "back20")
    s = c.add(Sum("++", dtype=SPEED), "s")
    c.connect(x, g1)
    c.connect(g1, to20, g20, d20, back20)
    c.connect(g1, to30, g30, back30)
    c.connect(back30, s.inp.u1)
    c.connect(back20, s.inp.u2)
    c.connect(s, a)
    c.connect(back30, b)
    return c


COMPONENTS = {"mr2": two_rates, "mr3": three_rates}


@pytest.fixture(scope="module")
def ecu_dir(tmp_path_factory) -> Path:
    ecu = ECU("mrecu", HOST_X86_64.with_base_rate(BASE), tuple(ECUComponent(f, BASE) for f in COMPONENTS.values()))
    return generate_ecu(ecu, tmp_path_factory.mktemp("gen")).path


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("sil-cache")


def _ticks(seconds: float) -> int:
    q = seconds_to_fraction(seconds) / seconds_to_fraction(BASE)
    assert q.denominator == 1
    return int(q)


def _manifest(ecu: Path, name: str) -> dict:
    return next(c for c in json.loads((ecu / "manifest.json").read_text())["components"] if c["name"] == name)


@pytest.mark.parametrize("name", list(COMPONENTS))
def test_a_generated_multi_rate_component_passes_its_own_interface_check(ecu_dir, cache, name):
    comp = COMPONENTS[name]()
    program = component_interface(comp, "fixed").program
    built = build_component(ecu_dir, name, "default", cache, model=comp)   # refused before the fix
    check_interface(built, comp)
    entries = _manifest(ecu_dir, name)["states"]
    # the model's states, by their model names, are the members of role "state", in program order
    assert [e["name"] for e in entries if e["role"] == "state"] == [f"{s.origin}/{s.name}" for s in program.states]
    held = [e for e in entries if e["role"] == "held"]
    assert held and all(e["c_name"].startswith("held_") and e["type"] == SPEED for e in held)
    assert len(entries) == len(program.states) + len(held)
    assert built.state_members("held") == tuple(e["c_name"] for e in held)
    assert set(built.fields("state")) == set(built.state_members("state")) | set(built.state_members("held"))


def _tampered(ecu_dir: Path, tmp_path: Path, name: str, edit) -> Path:
    dst = tmp_path / ecu_dir.name
    shutil.copytree(ecu_dir, dst)
    path = dst / "manifest.json"
    m = json.loads(path.read_text())
    edit(next(c for c in m["components"] if c["name"] == name), m)
    path.write_text(json.dumps(m))
    return dst


def _first_held(entry: dict) -> dict:
    return next(e for e in entry["states"] if e["role"] == "held")


@pytest.mark.parametrize("edit, message", [
    # a held value passed off as a model state: the model has no such state
    (lambda c, m: _first_held(c).update(role="state"), r"states: the manifest has 1 more: \[\('held_"),
    # a model state passed off as a held value: the model's state is missing
    (lambda c, m: [e for e in c["states"] if e["role"] == "state"][-1].update(role="held"),
     r"states: the model has 1 more: \[\('mr2/slow_delay/x', 'sfix16_En8'\)\]"),
    # no role at all (a version 1 manifest): neither silently a state nor silently ignored
    (lambda c, m: _first_held(c).pop("role"), r"role None is neither 'state' nor 'held'"),
    # a held member the manifest does not list: the built struct has it
    (lambda c, m: c["states"].remove(_first_held(c)), r"states members: built \[.*held_.*\] vs manifest"),
    # a held member of another C type than the struct's
    (lambda c, m: _first_held(c).update(ctype="int32_t"), r"states member held_\w+ \(held\): built C type int16_t "
                                                          r"vs manifest int32_t"),
    (lambda c, m: m.update(manifest_version=1), r"manifest_version: 1, this build reads 2"),
])
def test_held_members_are_checked_not_filtered_away(ecu_dir, cache, tmp_path, edit, message):
    ecu = _tampered(ecu_dir, tmp_path, "mr2", edit)
    with pytest.raises(SilError, match=message):
        build_component(ecu, "mr2", "default", cache, model=two_rates())


def _stepped_both(ecu_dir: Path, cache: Path, name: str, n: int, seed: int):
    """``n`` base ticks of the C component and of MIL-fixed on the same random stored inputs, the
    rates due at a tick called fastest first (then by offset), as the ECU scheduler does. After
    every tick: (the C outputs and model states, the MIL-fixed ones)."""
    comp = COMPONENTS[name]()
    program = component_interface(comp, "fixed").program
    ref = compile_component_step(program)
    built = build_component(ecu_dir, name, "default", cache, model=comp)
    m = built.manifest.to_dict()
    c_of_port = {e["name"]: e["c_name"] for e in m["inputs"] + m["outputs"]}
    by_function = {r["function"]: (r["period_ticks"], r["offset_ticks"]) for r in m["rates"]}
    c_rates = sorted((by_function[f"{name}_step_{s}"], built.step(s)) for s in built.rates)
    mil_rates = sorted(((_ticks(r.period), _ticks(r.offset)), i) for i, r in enumerate(program.rates))
    assert [t for t, _ in c_rates] == [t for t, _ in mil_rates]  # one C step function per model rate
    state, cal, inp, out = built.new_state(), built.default_cal(), built.new_inputs(), built.new_outputs()
    S = ref.init()
    mil_out = {n_: 0 for n_, _, _ in program.outputs}
    in_ports = [n_ for n_, _, _ in program.inputs]
    # stored inputs over at most +-6000 (about +-23 in sfix16_En8: the gains saturate some of the
    # time, not all of it), within each member's C type
    limits = {e["name"]: _helpers.CTYPE_RANGE[e["ctype"]] for e in m["inputs"]}
    bounds = {p: (max(limits[p][0], -6000), min(limits[p][1], 6000)) for p in in_ports}
    rng = random.Random(seed)
    rows = []
    for k in range(n):
        values = {p: rng.randint(*bounds[p]) for p in in_ports}
        for p, v in values.items():
            setattr(inp, c_of_port[p], v)
        for ((period, offset), step), (_, ri) in zip(c_rates, mil_rates):
            if k >= offset and (k - offset) % period == 0:
                step(state, cal, inp, out)
                mil_out.update(ref.step(ri, S, values))
        c_row = [getattr(out, c_of_port[p]) for p in mil_out] + [getattr(state, s) for s in built.state_members("state")]
        rows.append((c_row, [mil_out[p] for p in mil_out] + list(S[:len(program.states)])))
    return rows


@pytest.mark.parametrize("name", list(COMPONENTS))
def test_a_multi_rate_component_is_bit_exact_with_mil_fixed(ecu_dir, cache, name):
    rows = _stepped_both(ecu_dir, cache, name, 400, seed=3)
    for k, (c_row, mil_row) in enumerate(rows):
        assert c_row == mil_row, f"tick {k}: C {c_row} vs MIL-fixed {mil_row}"
    # the outputs moved: the comparison is of a running component, not of zeros
    assert len({tuple(r[0][:2]) for r in rows}) > 100


def loop2(comp: str = "mr2") -> Diagram:
    """A closed loop around the two-rate component: a sine reference, a first-order lag plant."""
    d = Diagram("loop2")
    ctrl = d.add(two_rates(comp), comp)
    ref = d.add(Sine(2.0, 0.7), "ref")
    plant = d.add(TransferFunction([1.0], [0.05, 1.0]), "plant")
    d.connect(ref, ctrl.inp.r, name="r")
    d.connect(plant, ctrl.inp.y, name="y")
    d.connect(ctrl.out.u, plant, name="u")
    d.log("r", "y", "u")
    return d


def loop3() -> Diagram:
    """The three-rate component (its outports listed b, a by its program, a, b by the loop)
    driving a plant."""
    d = Diagram("loop3")
    ctrl = d.add(three_rates(), "mr3")
    src = d.add(Sine(3.0, 1.3), "src")
    plant = d.add(TransferFunction([1.0], [0.05, 1.0]), "plant")
    d.connect(src, ctrl.inp.x, name="x")
    d.connect(ctrl.out.a, plant, name="a")
    d.name_signal(ctrl.out.b, "b")
    d.name_signal(plant, "y")
    d.log("x", "a", "b", "y")
    return d


LOOPS = {"loop2": (loop2, "mr2"), "loop3": (loop3, "mr3")}


@pytest.mark.parametrize("implementation", ["sil", "sil-accelerated"])
@pytest.mark.parametrize("loop", list(LOOPS))
def test_a_closed_loop_with_a_multi_rate_component_is_bit_exact_with_mil_fixed(ecu_dir, cache, loop, implementation):
    """Regression for loop3 under "sil": the harness wired ports to struct members by position,
    and the loop's port order (a, b) is not the generated struct's (b, a): SIL's a was C's b."""
    build, comp = LOOPS[loop]
    placements = {f"{loop}/{comp}": harness.Placement(ecu_dir, comp)}
    ref = Simulator(build(), mode="fixed", dt=BASE / 10).run(3.0)
    got = harness.run(build(), 3.0, implementation, dt=BASE / 10, cache_dir=cache, placements=placements)
    cmp = compare_bitexact(ref, got)
    assert cmp.ok, cmp.table()
    assert set(got.names) == set(ref.names)
    for name in got.names:   # every signal moved: the loop ran, it did not sit at zero
        assert np.ptp(got.signals[name]) > 0.1, name


def test_the_build_reads_the_manifest_format_codegen_writes():
    """sil.build keeps its own copy of the format constants (it is imported by sanitized child
    processes without codegen); the two must be the same format."""
    import codegen.package as package
    import sil.build as sb

    assert sb.MANIFEST_VERSION == package.MANIFEST_VERSION
    assert sb.STATE_ROLES == package.STATE_ROLES


def test_a_component_named_like_the_loop_runs_in_accelerated_sil(tmp_path, cache):
    """Found by review: the harness named every accelerated closed loop ``loop``, so a component
    whose C name is ``loop`` was refused (print_closed_loop refuses a clash). The loop's name is
    now one no component has."""
    ecu = ECU("loopecu", HOST_X86_64.with_base_rate(BASE), (ECUComponent(lambda: two_rates("loop"), BASE),))
    gen = generate_ecu(ecu, tmp_path)
    placements = {"loop2/loop": harness.Placement(gen.path, "loop")}
    ref = Simulator(loop2("loop"), mode="fixed", dt=BASE / 10).run(1.0)
    got = harness.run(loop2("loop"), 1.0, "sil-accelerated", dt=BASE / 10, cache_dir=cache, placements=placements)
    cmp = compare_bitexact(ref, got)
    assert cmp.ok, cmp.table()


def _slow_constants() -> Component:
    """A 10 ms component reading, through hold rate transitions, a Constant at 20 ms and a tunable
    Constant at 20 ms offset 10 ms."""
    from mbd.blocks import Constant
    c = Component("slowk", 0.01)
    c.inport("u", "sfix16_En8")
    ka = c.add(Constant(1.5, dtype="sfix16_En8", sample_time=0.02), "ka")
    ra = c.add(RateTransition(), "ra")
    c.connect(ka, ra)
    c.connect(ra, c.outport("ya", "sfix16_En8"))
    kb = c.add(Constant(2.5, dtype="sfix16_En8", tunable=True, sample_time=(0.02, 0.01)), "kb")
    rb = c.add(RateTransition(), "rb")
    c.connect(kb, rb)
    c.connect(rb, c.outport("yb", "sfix16_En8"))
    return c


@pytest.mark.parametrize("implementation", ["mil-fixed", "sil", "sil-accelerated"])
def test_slow_constants_reach_the_fast_rate_at_the_tick_after_their_first_hit(tmp_path, implementation):
    """Review of issue 10: a slow Constant was hoisted by the simulation (the fast side saw it at
    tick 0) but held by the C, and a tunable Constant at an offset rate was pinned by the
    simulation (0 until its first hit) but read in place by the C. docs/simulation.md: at a
    common hit the fast side runs first and reads what the slow rate computed at its previous
    hit, 0 before the first. So ya (hits at 0, 20 ms, ...) is 0 at tick 0 and 1.5 from 10 ms on;
    yb (first hit at 10 ms) is 0 at ticks 0 and 1 and 2.5 from 20 ms on."""
    d = Diagram("slowloop")
    comp = d.add(_slow_constants(), "slowk")
    d.connect(d.add(Sine(1.0, 1.0), "src"), comp.inp.u)
    d.name_signal(comp.out.ya, "ya")
    d.name_signal(comp.out.yb, "yb")
    d.log("ya", "yb")
    if implementation == "mil-fixed":
        got = Simulator(d, mode="fixed").run(0.05)
    else:
        gen = generate_ecu(ECU("slowecu", HOST_X86_64.with_base_rate(0.01), (ECUComponent(_slow_constants, 0.01),)),
                           tmp_path / "gen")
        got = harness.run(d, 0.05, implementation, cache_dir=tmp_path / "cache",
                          placements={"slowloop/slowk": harness.Placement(gen.path, "slowk")})
    assert list(got.signals["ya"]) == [0.0, 1.5, 1.5, 1.5, 1.5, 1.5]
    assert list(got.signals["yb"]) == [0.0, 0.0, 2.5, 2.5, 2.5, 2.5]
