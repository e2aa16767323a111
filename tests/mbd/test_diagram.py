"""Build-time validation: every failure raises a specific error naming the block path."""
import pytest

from mbd.blocks import Constant, Gain, Integrator, Saturation, Sum, UnitDelay
from mbd.compiler import compile_model
from mbd.diagram import Component, Diagram
from mbd.errors import (AlgebraicLoopError, DiagramError, MultipleDriversError, ParameterError,
                        SampleTimeError, TypeInferenceError, TypeMismatchError, UnconnectedInputError)


def test_unconnected_input_names_block_and_port():
    d = Diagram("top")
    d.add(Gain(2.0), "g")
    with pytest.raises(UnconnectedInputError, match=r"top/g: input 'u' is not connected"):
        compile_model(d)


def test_unconnected_subsystem_input_is_reported_at_the_subsystem():
    d = Diagram("top")
    sub = d.add(Diagram("sub"))
    i = sub.inport("x")
    g = sub.add(Gain(1.0), "g")
    sub.connect(i, g)
    with pytest.raises(UnconnectedInputError, match=r"top/sub: input 'x'"):
        compile_model(d)


def test_two_drivers_on_one_input():
    d = Diagram("top")
    a, b, g = d.add(Constant(1.0), "a"), d.add(Constant(2.0), "b"), d.add(Gain(1.0), "g")
    d.connect(a, g)
    with pytest.raises(MultipleDriversError, match="top/g"):
        d.connect(b, g)


def test_type_mismatch_without_explicit_conversion():
    d = Diagram("top")
    c = d.add(Constant(1.0), "c")                      # double
    z = d.add(UnitDelay(0.0, dtype="sfix16_En8", sample_time=0.1), "z")
    d.connect(c, z)
    with pytest.raises(TypeMismatchError, match=r"top/z: input 'u' requires sfix16_En8 .* double"):
        compile_model(d)


def test_component_outport_type_is_required():
    d = Diagram("top")
    comp = d.add(Component("ctrl", 0.01))
    i = comp.inport("u", "sfix16_En8")
    o = comp.outport("y", "sfix16_En4")
    comp.connect(i, o)
    d.connect(d.add(Constant(1.0), "c"), comp.inp.u)
    with pytest.raises(TypeMismatchError, match=r"top/ctrl/y: outport requires sfix16_En4"):
        compile_model(d, "fixed")


def test_sample_time_conflict_between_two_discrete_rates():
    d = Diagram("top")
    c = d.add(Constant(1.0), "c")
    z1 = d.add(UnitDelay(sample_time=0.1), "z1")
    z2 = d.add(UnitDelay(sample_time=0.2), "z2")
    s = d.add(Sum("++"), "s")
    d.connect(c, z1)
    d.connect(c, z2)
    d.connect(z1, s.inp.u1)
    d.connect(z2, s.inp.u2)
    with pytest.raises(SampleTimeError, match=r"top/s: inherits conflicting sample times"):
        compile_model(d)


def test_discrete_block_fed_by_another_rate_needs_a_rate_transition():
    d = Diagram("top")
    c = d.add(Constant(1.0), "c")
    z1 = d.add(UnitDelay(sample_time=0.1), "z1")
    z2 = d.add(UnitDelay(sample_time=0.2), "z2")
    d.connect(c, z1)
    d.connect(z1, z2)
    with pytest.raises(SampleTimeError, match=r"top/z2: .*RateTransition"):
        compile_model(d)


def test_continuous_block_inside_a_component_is_rejected():
    d = Diagram("top")
    comp = d.add(Component("ctrl", 0.01))
    i = comp.inport("u", "double")
    integ = comp.add(Integrator(), "integ")
    o = comp.outport("y", "double")
    comp.connect(i, integ)
    comp.connect(integ, o)
    d.connect(d.add(Constant(1.0), "c"), comp.inp.u)
    with pytest.raises(SampleTimeError, match=r"top/ctrl/integ: a continuous block cannot sit inside"):
        compile_model(d)


def test_algebraic_loop_names_every_block_on_it():
    d = Diagram("top")
    c = d.add(Constant(1.0), "c")
    s = d.add(Sum("+-"), "s")
    g1 = d.add(Gain(0.5), "g1")
    g2 = d.add(Gain(2.0), "g2")
    d.connect(c, s.inp.u1)
    d.connect(s, g1)
    d.connect(g1, g2)
    d.connect(g2, s.inp.u2)
    with pytest.raises(AlgebraicLoopError) as e:
        compile_model(d)
    assert sorted(e.value.blocks) == ["top/g1", "top/g2", "top/s"]
    msg = str(e.value)
    assert all(p in msg for p in ("top/g1", "top/g2", "top/s"))


def test_a_loop_through_a_delay_is_not_algebraic():
    d = Diagram("top")
    c = d.add(Constant(1.0), "c")
    s = d.add(Sum("++"), "s")
    z = d.add(UnitDelay(sample_time=0.1), "z")
    d.connect(c, s.inp.u1)
    d.connect(s, z)
    d.connect(z, s.inp.u2)
    d.log(s.out.y, name="s")          # live: an unlogged loop would be removed as dead code
    p = compile_model(d)
    order = [b.path for b in p.blocks]
    assert order.index("top/z") < order.index("top/s")


def test_parameter_not_representable_in_its_declared_type():
    d = Diagram("top")
    d.add(Constant(300.0, dtype="int8"), "c")
    with pytest.raises(ParameterError, match=r"top/c: value = 300.0 is not representable in int8"):
        compile_model(d)


def test_gain_parameter_type_overflow():
    d = Diagram("top")
    c = d.add(Constant(1.0), "c")
    g = d.add(Gain(5.0, param_type="sfix8_En6"), "g")   # range [-2, 1.984]
    d.connect(c, g)
    with pytest.raises(ParameterError, match="top/g"):
        compile_model(d)


def test_component_inport_needs_a_type():
    d = Diagram("top")
    comp = d.add(Component("ctrl", 0.01))
    comp.inport("u")
    with pytest.raises(DiagramError, match=r"top/ctrl/u: a component inport needs a data type"):
        compile_model(d)


def test_unknown_ports_and_duplicate_names_are_reported():
    d = Diagram("top")
    g = d.add(Gain(1.0), "g")
    with pytest.raises(DiagramError, match=r"top/g: has no output port 'v'"):
        g.out.v
    with pytest.raises(DiagramError, match="already exists"):
        d.add(Gain(1.0), "g")


def test_types_and_sample_times_are_propagated():
    d = Diagram("top")
    comp = d.add(Component("ctrl", 0.05))
    i = comp.inport("u", "sfix16_En8")
    g = comp.add(Gain(0.5), "g")            # inherits the input type and the component rate
    sat = comp.add(Saturation(-1, 1), "sat")
    o = comp.outport("y", "sfix16_En8")
    comp.connect(i, g, sat, o)
    d.connect(d.add(Constant(3.0), "c"), comp.inp.u)
    d.log(comp.out.y, name="y")
    p = compile_model(d, "fixed")
    codes = {b.path: b for b in p.blocks}
    assert codes["top/ctrl/g"].sample.period == 0.05
    assert codes["top/ctrl/sat"].outputs["y"].type.name == "sfix16_En8"
    assert p.signals[0].var.type.name == "sfix16_En8"


def test_inherited_type_that_cannot_be_inferred():
    d = Diagram("top")
    z1 = d.add(UnitDelay(sample_time=0.1), "z1")
    z2 = d.add(UnitDelay(sample_time=0.1), "z2")
    d.connect(z1, z2)
    d.connect(z2, z1)
    with pytest.raises(TypeInferenceError, match="top/z"):
        compile_model(d)


def test_nested_subsystems_flatten_with_paths():
    d = Diagram("top")
    outer = d.add(Diagram("outer"))
    inner = outer.add(Diagram("inner"))
    ii, io = inner.inport("a"), inner.outport("b")
    g = inner.add(Gain(3.0), "g")
    inner.connect(ii, g, io)
    oi, oo = outer.inport("x"), outer.outport("y")
    outer.connect(oi, inner.inp.a)
    outer.connect(inner.out.b, oo)
    c = d.add(Constant(2.0), "c")
    d.connect(c, outer.inp.x)
    d.log(outer.out.y, name="y")
    p = compile_model(d)
    assert "top/outer/inner/g" in [b.path for b in p.blocks]
    assert p.signals[0].source == "top/outer/inner/g.y"


def test_component_outport_needs_a_type():
    d = Diagram("top")
    comp = d.add(Component("ctrl", 0.01))
    i, o = comp.inport("u", "int16"), comp.outport("y")
    comp.connect(i, o)
    d.connect(d.add(Constant(1.0, dtype="int16"), "c"), comp.inp.u)
    with pytest.raises(DiagramError, match=r"top/ctrl/y: a component outport needs a data type"):
        compile_model(d)


def test_inport_rounding_mode_is_validated_when_declared():
    comp = Component("ctrl", 0.01)
    with pytest.raises(DiagramError, match=r"inport 'u': .*bogus"):
        comp.inport("u", "int16", rnd="bogus")


def test_a_component_runs_as_a_unit_so_a_loop_through_it_needs_an_outside_delay():
    # Inside, the output is a delayed input (no feedthrough); outside, a gain closes the loop.
    # Block by block there is no algebraic loop, but the component's step function needs all its
    # inputs before it runs, as on the ECU: the loop is reported.
    d = Diagram("top")
    comp = d.add(Component("ctrl", 0.01))
    i, o = comp.inport("u", "double"), comp.outport("y", "double")
    z = comp.add(UnitDelay(0.0, dtype="double"), "z")
    comp.connect(i, z, o)
    g = d.add(Gain(0.5), "g")
    d.connect(comp.out.y, g)
    d.connect(g, comp.inp.u)
    with pytest.raises(AlgebraicLoopError) as e:
        compile_model(d)
    assert "top/g" in e.value.blocks and any(b.startswith("top/ctrl/") for b in e.value.blocks)


def test_component_blocks_run_after_its_inputs_and_before_its_readers():
    d = Diagram("top")
    src = d.add(Constant(1.0), "src")
    pre = d.add(Gain(2.0, sample_time=0.01), "pre")
    comp = d.add(Component("ctrl", 0.01))
    i, o = comp.inport("u", "double"), comp.outport("y", "double")
    g1 = comp.add(Gain(3.0), "g1")
    g2 = comp.add(Gain(4.0), "g2")
    comp.connect(i, g1, g2, o)
    post = d.add(Gain(5.0, sample_time=0.01), "post")
    d.connect(src, pre, comp.inp.u)
    d.connect(comp.out.y, post)
    d.log(post.out.y, name="post")    # live: unlogged, post would be removed as dead code
    order = [b.path for b in compile_model(d).blocks]
    inside = [k for k, p in enumerate(order) if p.startswith("top/ctrl/")]
    assert order.index("top/pre") < min(inside) and max(inside) < order.index("top/post")
    assert inside == list(range(min(inside), max(inside) + 1))      # contiguous


def test_components_are_found_by_path_below_the_diagram():
    def comp(name: str) -> Component:
        c = Component(name, 0.01)
        c.connect(c.inport("u", "sfix16_En8"), c.add(Gain(1.0), "g"), c.outport("y", "sfix16_En8"))
        return c

    root = Diagram("car")
    sub = root.add(Diagram("chassis"))
    root.add(comp("cruise_ctrl"), "cc")
    sub.add(comp("abs_ctrl"))
    found = root.components()
    assert list(found) == ["chassis/abs_ctrl", "cc"]       # insertion order: chassis came first
    assert [c.name for c in found.values()] == ["abs_ctrl", "cc"] and found["cc"].path == "car/cc"
    assert sub.components() == {"abs_ctrl": found["chassis/abs_ctrl"]}


def test_each_block_remembers_the_line_of_code_that_added_it():
    """``Diagram.add`` records its caller (the user's line, not a line of mbd): the report links a
    traced block to it. A port added through ``inport`` is recorded at the ``inport`` call."""
    import inspect

    here = inspect.currentframe()
    assert here is not None
    c = Component("c", period=0.01)
    line_inport = here.f_lineno + 1
    c.inport("x", "sfix16_En8")
    line_gain = here.f_lineno + 1
    c.add(Gain(2.0), "g")
    assert c.source_of("x") == (__file__, line_inport)
    assert c.source_of("g") == (__file__, line_gain)
    assert c.source_of("nothing") is None
