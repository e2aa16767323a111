"""A component replaced by an outside implementation gives the same closed loop: here the outside
implementation is the component compiled on its own and stepped from outside, which is exactly
how the compiled C is stepped in SIL."""
import numpy as np
import pytest

from models import cruise_control as cc
from mbd.compiler import compile_model, component_interface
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
