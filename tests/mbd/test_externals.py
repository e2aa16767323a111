"""A component replaced by an outside implementation gives the same closed loop: here the outside
implementation is the component compiled on its own and stepped from outside, which is exactly
how the compiled C is stepped in SIL."""
import random

import numpy as np
import pytest

from difftest import fuzz
from models import cruise_control as cc
from mbd.blocks import Sine
from mbd.compiler import compile_model, component_interface
from mbd.diagram import Diagram
from mbd.errors import SimulationError
from mbd.pybackend import ExternalComponent, compile_component_step, compile_simulation
from mbd.simulate import Simulator


def alone_initial(comp):
    return compile_component_step(component_interface(comp, "fixed").program).init()[0]


def stepped_from_outside(comp, program):
    """An ExternalComponent running ``comp``'s own program (component_interface) step by step."""
    alone = compile_component_step(component_interface(comp, "fixed").program)
    state = alone.init()
    io = program.component_io[comp.path]
    names = [n for n, _ in io.inports]
    rates = {(r.period, r.offset): i for i, r in enumerate(program.rates)}
    calls, outputs = [], {}
    for local, rate in enumerate(alone.program.rates):
        ri = rates[(rate.period, rate.offset)]
        outs = alone.outputs_of_rate[local]

        def call(*values, local=local, outs=outs):
            got = alone.step(local, state, dict(zip(names, values)))
            return tuple(got[o] for o in outs)
        calls.append((ri, call))
        outputs[ri] = outs
    return ExternalComponent(calls, outputs), state


@pytest.mark.parametrize("scenario", ["hill_6deg", "set_speed_step"])
def test_a_component_stepped_from_outside_reproduces_mil_fixed(scenario):
    sc = cc.SCENARIOS[scenario]
    model = sc.build()
    ref = Simulator(model, mode="fixed", dt=sc.dt).run(30.0)
    p = compile_model(model, "fixed", solver_step=sc.dt)
    comp = model.find("cruise_ctrl")
    ext, state = stepped_from_outside(comp, p)
    sim = compile_simulation(p, "rk4", sc.dt, externals={comp.path: ext})
    assert "cruise/cruise_ctrl/pi" not in sim.source.split("(external)")[0].split("for k in")[1]
    logs, _ = sim.run(30000)
    for sig, log in zip(p.signals, logs):
        np.testing.assert_array_equal(np.asarray(log), ref.stored[sig.name], err_msg=sig.name)
    # the outside step also ran its update at the last tick, which MIL stops before: one more step
    assert state[0] != alone_initial(comp)


def test_a_signal_inside_a_replaced_component_is_refused():
    model = cc.SCENARIOS["hill_4deg"].build()
    comp = model.find("cruise_ctrl")
    comp.log("e")
    p = compile_model(model, "fixed", solver_step=cc.DT)
    ext, _ = stepped_from_outside(comp, p)
    with pytest.raises(SimulationError, match=r"signal 'e' .* is inside a component"):
        compile_simulation(p, "rk4", cc.DT, externals={comp.path: ext})


# ===================================================================== random components, inline and outside
def _driven(spec: dict) -> Diagram:
    """The random component of ``spec`` in a loop: a Sine into each inport (its amplitude 0.9 of
    the inport type's range, 3 for a floating one; a boolean inport reads it as nonzero), each
    outport logged."""
    d = Diagram("drv")
    comp = d.add(fuzz.build_component(spec), "c")
    for i, (name, v, _) in enumerate(component_interface(fuzz.build_component(spec), "fixed").program.inputs):
        t = v.type
        amp = 3.0 if t.is_float else 1.0 if t.is_bool else 0.9 * max(abs(t.min_real), abs(t.max_real))
        d.connect(d.add(Sine(amp, 3.1 + 1.7 * i), f"src{i}"), comp.inp[name])
    for name in [p.name for p in comp.outputs]:
        d.name_signal(comp.out[name], f"o_{name}")
        d.log(f"o_{name}")
    return d


def _inline_equals_outside(spec: dict, t_end: float = 0.3) -> bool:
    """Simulate ``spec``'s component inline in a loop and stepped from outside; assert every
    logged sample is the same (any NaN equals any NaN). True when the component is multi-rate."""
    spec = {k: v for k, v in spec.items() if k != "cal"}   # the loop has no way to set calibrations
    model = _driven(spec)
    ref = Simulator(model, mode="fixed").run(t_end)
    p = compile_model(_driven(spec), "fixed")
    comp = model.find("c")
    ext, _ = stepped_from_outside(comp, p)
    logs, _ = compile_simulation(p, "rk4", externals={comp.path: ext}).run(len(ref.time) - 1)
    for sig, log in zip(p.signals, logs):
        a, b = np.asarray(log, dtype=float), np.asarray(ref.stored[sig.name], dtype=float)
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        assert same.all(), (spec["name"], sig.name, int(np.argmin(same)), a[~same][:3], b[~same][:3])
    return len(p.rates) > 1


def _specs(seeds: range) -> list[dict]:
    return [fuzz.random_valid_spec(random.Random(seed), 10, name="fz") for seed in seeds]


def test_random_components_run_inline_as_they_run_stepped_from_outside():
    """The random-diagram campaign compares each component's C with its own step functions
    (``compile_component_step``), which print the same tick plan; this closes the other side:
    the component simulated inline in a loop (what MIL-fixed and ``mbd verify``'s back-to-back
    run) against the same loop with the component stepped from outside (what SIL does with the
    C). Review of issue 10: a slow Constant read at a faster rate, or a calibration at an offset
    rate, differed here at the first ticks; about 1 spec in 400 draws such a case, and seeds 273
    and 552 of this range are two the review found. Multi-rate components come with offsets, rate
    transitions, lookups and mixed types (difftest.fuzz.FEATURES)."""
    multirate = sum(_inline_equals_outside(spec) for spec in _specs(range(250, 560)))
    assert multirate >= 60, multirate


@pytest.mark.slow
def test_many_random_components_run_inline_as_they_run_stepped_from_outside():
    multirate = sum(_inline_equals_outside(spec) for spec in _specs(range(600, 4600)))
    assert multirate >= 800, multirate
