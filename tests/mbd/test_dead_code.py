"""Dead-code removal (block reduction, docs/ir.md "Dead code"): a block none of whose outputs
reaches an outport, a logged signal or the state of a live block is removed from the compiled
program, for both backends, and reported as a Diagnostic naming it; within a live block an op
whose value nothing live reads is removed. Component inports and outports always stay.

Checks: the program's blocks, states and diagnostics; the generated C built with gcc and clang
``-Wall -Wextra -Werror`` (an unread ``const`` local is -Wunused-variable); the MIL results of the
live signals against independent formulas and against the same model without the dead blocks."""
from __future__ import annotations

import random
from fractions import Fraction
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mbd.block import Block, Port
from mbd.blocks import Constant, Gain, Integrator, Sum, UnitDelay
from mbd.compiler import DEAD_BLOCK_MESSAGE, compile_model, component_interface
from mbd.diagram import Component, Diagram
from mbd.simulate import simulate

STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-DMBD_HOST_BUILD"]
COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]


def _component_with_a_dead_gain() -> Component:
    """y = 2 u; a Gain of u connected to nothing; an inport nothing reads."""
    c = Component("ctl", 0.01)
    u = c.inport("u", "sfix16_En8")
    c.inport("spare", "int16")                    # unused: still part of the interface
    y = c.outport("y", "sfix16_En8")
    live = c.add(Gain(2.0, dtype="sfix16_En8"), "live")
    c.connect(u, live, y)
    dead = c.add(Gain(3.0, dtype="sfix16_En8"), "dead")
    c.connect(u, dead)
    return c


class _Wasteful(Block):
    """y = u + 1, and an intermediate ``u * 3`` that the lowering computes but never uses."""

    def __init__(self, name: str | None = None):
        super().__init__(name)
        self.inputs = [Port("u")]
        self.outputs = [Port("y")]

    def output(self, b, u):
        b.mul(u["u"], b.const(3.0, "int16"), b.in_type("u"), hint="unused")
        return {"y": b.add(u["u"], b.const(1.0, b.in_type("u")), b.out_type("y"))}


def _component_with_dead_state_and_an_unused_intermediate() -> Component:
    c = Component("st", 0.01)
    u = c.inport("u", "int16")
    y = c.outport("y", "int16")
    w = c.add(_Wasteful(), "w")
    c.connect(u, w, y)
    # a counter loop and a delay whose outputs feed nothing: unobservable states
    one = c.add(Constant(1.0, dtype="int16"), "one")
    s = c.add(Sum("++", dtype="int16"), "count")
    z = c.add(UnitDelay(0.0, "int16"), "count_z")
    c.connect(one, s.inp.u1)
    c.connect(z, s.inp.u2)
    c.connect(s, z)
    c.connect(u, c.add(UnitDelay(0.0, "int16"), "lonely_delay"))
    return c


def test_a_gain_connected_to_nothing_is_removed_and_reported():
    p = component_interface(_component_with_a_dead_gain()).program
    paths = [c.path for c in p.blocks]
    assert "ctl/dead" not in paths and "ctl/live" in paths
    assert [(d.path, d.message) for d in p.diagnostics] == [("ctl/dead", DEAD_BLOCK_MESSAGE)]
    assert [n for n, _, _ in p.inputs] == ["u", "spare"]      # the interface keeps every inport
    assert [n for n, _, _ in p.outputs] == ["y"]
    assert all(op.origin != "ctl/dead" for c in p.blocks for op in c.output_ops + c.update_ops)


def test_dead_states_and_unused_intermediates_are_removed():
    p = component_interface(_component_with_dead_state_and_an_unused_intermediate()).program
    assert sorted(d.path for d in p.diagnostics if d.message == DEAD_BLOCK_MESSAGE) == \
        ["st/count", "st/count_z", "st/lonely_delay", "st/one"]
    assert p.states == []                              # every state was unobservable
    w = next(c for c in p.blocks if c.path == "st/w")
    assert [op.kind for op in w.output_ops] == ["const", "add"]      # the unread mul is gone
    assert "st/w" not in {d.path for d in p.diagnostics}            # a live block is not reported


def test_a_state_read_by_a_live_block_keeps_its_update():
    # the counter's delay feeds the (logged) sum: both live, the update is kept
    d = Diagram("m")
    one = d.add(Constant(1.0), "one")
    s = d.add(Sum("++", sample_time=0.1), "s")
    z = d.add(UnitDelay(0.0, sample_time=0.1), "z")
    d.connect(one, s.inp.u1)
    d.connect(z, s.inp.u2)
    d.connect(s, z)
    d.log(s.out.y, name="count")
    p = compile_model(d)
    assert {c.path for c in p.blocks} == {"m/one", "m/s", "m/z"} and len(p.states) == 1
    assert [op.kind for op in next(c for c in p.blocks if c.path == "m/z").update_ops] == ["update"]
    np.testing.assert_array_equal(simulate(d, 1.0)["count"], np.arange(1, 12))


def _decay_model(with_dead: bool) -> Diagram:
    """x' = -x, x(0) = 1, logged; optionally with dead continuous and discrete blocks."""
    d = Diagram("m")
    x = d.add(Integrator(1.0), "x")
    g = d.add(Gain(-1.0), "g")
    d.connect(x, g)
    d.connect(g, x)
    d.log(x.out.y, name="x")
    if with_dead:
        ghost = d.add(Integrator(5.0), "ghost")       # integrates x, read by nothing
        d.connect(x, ghost)
        d.connect(ghost, d.add(Gain(7.0), "ghost_gain"))
        d.connect(x, d.add(UnitDelay(0.0, sample_time=0.05), "sampled"))
    return d


def test_live_mil_results_are_unchanged_by_dead_blocks():
    h = 0.01
    plain = simulate(_decay_model(False), 1.0, dt=h)
    with_dead = simulate(_decay_model(True), 1.0, dt=h)
    np.testing.assert_array_equal(with_dead["x"], plain["x"])
    amp = 1 - h + h**2 / 2 - h**3 / 6 + h**4 / 24     # RK4's factor per step on x' = -x
    np.testing.assert_allclose(plain["x"], amp ** np.arange(101), rtol=1e-13, atol=0)
    p = compile_model(_decay_model(True), solver_step=h)
    assert sorted(d.path for d in p.diagnostics) == ["m/ghost", "m/ghost_gain", "m/sampled"]
    assert [s.origin for s in p.states] == ["m/x"]


def _build_warning_free(comps: list, tmp_path: Path, compiler: str) -> list[str]:
    from codegen.package import generate_ecu
    from codegen.profiles import HOST_X86_64
    from codegen.ecu import ECU

    failures = []
    for i, comp in enumerate(comps):
        out = tmp_path / f"{compiler}_{i}"
        gen = generate_ecu(ECU("deadcode", HOST_X86_64, [comp]), out)
        for c_file in sorted(gen.path.glob("*.c")):
            if c_file.name == "main.c":
                continue
            r = subprocess.run([compiler, *STRICT, "-I", str(gen.path), "-c", str(c_file),
                                "-o", str(out / (c_file.stem + ".o"))], capture_output=True, text=True)
            if r.returncode != 0:
                failures.append(f"{comp.name} {c_file.name}:\n{r.stderr}")
    return failures


@pytest.mark.skipif(not COMPILERS, reason="gcc or clang is needed")
@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.sil
def test_components_with_dead_code_build_warning_free(tmp_path, compiler):
    comps = [_component_with_a_dead_gain(), _component_with_dead_state_and_an_unused_intermediate()]
    assert _build_warning_free(comps, tmp_path, compiler) == []
    src = (tmp_path / f"{compiler}_0" / "deadcode" / "ctl.c").read_text()
    assert "dead" not in src.replace("deadcode", "")             # no code for the dead gain


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_random_components_build_warning_free(tmp_path):
    # the fuzzer's components (before the fix, 18 of 63 left an unused const local)
    from difftest.fuzz import random_component
    rng = random.Random(20261216)
    comps = [random_component(rng, name=f"fz{i}") for i in range(24)]
    assert _build_warning_free(comps, tmp_path, "gcc") == []


def _component_with_a_self_comparison() -> Component:
    """y = (r != r) and z = (r >= r) for r, a slow copy of u: one signal on both inputs. The
    found case (campaign seed 5, d48): after the printer folded ``r != r`` the copy of u that
    only it read was left as an unused local."""
    from mbd.blocks import LogicalOperator, RateTransition, RelationalOperator

    c = Component("selfcmp", 0.02)
    u = c.inport("u", "ufix13_E7")
    r = c.add(RateTransition(sample_time=(0.1, 0.08)), "r")
    c.connect(u, r)
    outs = {}
    for name, op in (("ne", "~="), ("ge", ">=")):
        cmp = c.add(RelationalOperator(op, sample_time=(0.1, 0.08)), name)
        c.connect(r, cmp.inp.u1)
        c.connect(r, cmp.inp.u2)
        back = c.add(RateTransition(), f"{name}_back")
        c.connect(cmp, back)
        outs[name] = back
    x = c.add(LogicalOperator("XOR", 2), "x")
    c.connect(u, x.inp.u1)
    c.connect(u, x.inp.u2)
    for name, blk in (*outs.items(), ("xor", x)):
        c.connect(blk, c.outport(f"y_{name}", "boolean"))
    return c


def test_a_self_comparison_is_folded_and_what_only_it_read_is_removed():
    from mbd.pybackend import compile_component_step

    p = component_interface(_component_with_a_self_comparison()).program
    folded = {c.path: [op.kind for op in c.output_ops] for c in p.blocks if c.path in ("selfcmp/ne", "selfcmp/ge")}
    assert folded == {"selfcmp/ne": ["const"], "selfcmp/ge": ["const"]}
    assert "selfcmp/r" in {d.path for d in p.diagnostics if d.message == DEAD_BLOCK_MESSAGE}
    # R9 compares exact values: r != r is false and r >= r true for every r; u xor u is false.
    # The slow rate (0.1 s, offset 0.08 s) first runs at the 5th 20 ms tick: before it, its
    # outputs read 0, and the fast rate runs first in a tick (rate-monotonic, as on the ECU), so
    # it sees the slow value from the next tick on
    step = compile_component_step(p)
    state = step.init()
    fast = next(i for i, r in enumerate(p.rates) if r.exact_period == Fraction(1, 50))
    slow = 1 - fast
    seen = []
    for k in range(12):
        u = random.Random(k).randrange(0, 1 << 13)
        seen.append(step.step(fast, state, {"u": u}))
        if k >= 4 and (k - 4) % 5 == 0:
            step.step(slow, state, {"u": u})
    assert all(y["y_xor"] == 0 and y["y_ne"] == 0 for y in seen)
    assert [y["y_ge"] for y in seen] == [0] * 5 + [1] * 7


@pytest.mark.skipif(not COMPILERS, reason="gcc or clang is needed")
@pytest.mark.parametrize("compiler", COMPILERS)
@pytest.mark.sil
def test_a_self_comparison_builds_warning_free(tmp_path, compiler):
    assert _build_warning_free([_component_with_a_self_comparison()], tmp_path, compiler) == []
