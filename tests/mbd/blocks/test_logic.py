"""Logic blocks: expected values from numpy / exact Fractions applied to the logged inputs."""
from __future__ import annotations

import operator
from fractions import Fraction

import numpy as np
import pytest

from mbd.blocks import (CompareToConstant, Constant, LogicalOperator, PiecewiseLinear, Pulse,
                        RelationalOperator, Step, Switch)
from mbd.diagram import Diagram
from mbd.errors import ParameterError
from mbd.simulate import simulate

from support.block_harness import exact, run, sweep

OPS = {"==": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le, ">": operator.gt,
       ">=": operator.ge}


# ===================================================================== RelationalOperator
@pytest.mark.parametrize("op", list(OPS))
def test_relational_operator_exact_across_binary_points(op):
    feeds = {"u1": sweep(-2, 2), "u2": Constant(0.75)}
    r = run(RelationalOperator(op), feeds, 1.0, "fixed", {"u1": "sfix8_En2", "u2": "sfix16_En9"})
    expected = [1 if OPS[op](a, b) else 0 for a, b in zip(exact(r, "u1"), exact(r, "u2"))]
    assert list(r.stored["y"]) == expected
    assert r.types["y"].name == "boolean"
    assert 0 < sum(expected) < len(expected) or op in ("==", "!=")


def test_relational_operator_spec_examples():
    # sfix8_En1 1.5 equals sfix16_En8 1.5; ufix8 1 is greater than sfix8_En7 0.9921875
    r = run(RelationalOperator("=="), {"u1": Constant(1.5), "u2": Constant(1.5)}, 0.02, "fixed",
                  {"u1": "sfix8_En1", "u2": "sfix16_En8"})
    assert np.all(r["y"] == 1)
    r = run(RelationalOperator(">"), {"u1": Constant(1.0), "u2": Constant(0.9921875)}, 0.02, "fixed",
                  {"u1": "ufix8", "u2": "sfix8_En7"})
    assert np.all(r["y"] == 1)


def test_relational_operator_float_and_alias():
    r = run(RelationalOperator("~="), {"u1": sweep(-1, 1), "u2": Constant(0.0)}, 1.0)
    np.testing.assert_array_equal(r["y"], (r["u1"] != 0).astype(float))


def test_relational_operator_unknown_op():
    with pytest.raises(ParameterError, match="rel.*relational operator"):
        RelationalOperator("<>", name="rel")


# ===================================================================== LogicalOperator
def pulses():
    # three pulse trains whose on/off combinations cover all 8 cases over 1 s
    return {"u1": Pulse(1.0, 0.2, 0.5), "u2": Pulse(2.0, 0.4, 0.5), "u3": Pulse(-1.0, 0.8, 0.5)}


@pytest.mark.parametrize("op,ref", [
    ("AND", lambda a, b, c: a & b & c),
    ("OR", lambda a, b, c: a | b | c),
    ("NAND", lambda a, b, c: ~(a & b & c)),
    ("NOR", lambda a, b, c: ~(a | b | c)),
    ("XOR", lambda a, b, c: a ^ b ^ c),
])
def test_logical_operator_three_inputs(op, ref):
    r = run(LogicalOperator(op, 3), pulses(), 0.8)
    a, b, c = (r[p] != 0 for p in ("u1", "u2", "u3"))
    combos = {(x, y, z) for x, y, z in zip(a, b, c)}
    assert len(combos) == 8
    np.testing.assert_array_equal(r["y"], ref(a, b, c).astype(float))
    assert r.types["y"].name == "boolean"


def test_logical_operator_not_and_two_input_xor():
    r = run(LogicalOperator("NOT"), {"u": Pulse(0.5, 0.2, 0.5)}, 0.4)
    np.testing.assert_array_equal(r["y"], (r["u"] == 0).astype(float))
    p = pulses()
    r = run(LogicalOperator("xor"), {"u1": p["u1"], "u2": p["u2"]}, 0.4)
    np.testing.assert_array_equal(r["y"], ((r["u1"] != 0) != (r["u2"] != 0)).astype(float))


def test_logical_operator_fixed_point_inputs_are_true_when_nonzero():
    feeds = {"u1": sweep(-1, 1), "u2": Constant(0.001)}
    r = run(LogicalOperator("AND"), feeds, 1.0, "fixed", {"u1": "sfix8_En2", "u2": "sfix16_En12"})
    expected = [1 if (a != 0 and b != 0) else 0 for a, b in zip(exact(r, "u1"), exact(r, "u2"))]
    assert list(r.stored["y"]) == expected
    assert exact(r, "u2")[0] != 0


@pytest.mark.parametrize("args,match", [
    (("MAYBE",), "unknown logical operator"),
    (("NOT", 2), "exactly one input"),
    (("AND", 1), "n >= 2"),
])
def test_logical_operator_validation(args, match):
    with pytest.raises(ParameterError, match=f"lg.*{match}"):
        LogicalOperator(*args, name="lg")


# ===================================================================== CompareToConstant
@pytest.mark.parametrize("op", list(OPS))
@pytest.mark.parametrize("constant", [0.3, -0.25, 0.0])
def test_compare_to_constant_exact_fixed(op, constant):
    r = run(CompareToConstant(op, constant), {"u": sweep(-1, 1)}, 1.0, "fixed", {"u": "sfix16_En8"})
    expected = [1 if OPS[op](u, Fraction(constant)) else 0 for u in exact(r, "u")]
    assert list(r.stored["y"]) == expected


def test_compare_to_constant_between_grid_points():
    # 0.3 lies between 76/256 and 77/256: u == 0.3 is never true, u >= 0.3 starts at 77/256
    def src():
        return PiecewiseLinear([0, 1], [75 / 256, 79 / 256])

    r = run(CompareToConstant(">=", 0.3), {"u": src()}, 1.0, "fixed", {"u": "sfix16_En8"})
    assert list(r.stored["y"]) == [1 if u >= Fraction(77, 256) else 0 for u in exact(r, "u")]
    assert {Fraction(76, 256), Fraction(77, 256)} <= set(exact(r, "u"))
    r = run(CompareToConstant("==", 0.3), {"u": src()}, 1.0, "fixed", {"u": "sfix16_En8"})
    assert np.all(r["y"] == 0)


@pytest.mark.parametrize("op,constant,value", [
    ("<", 200.0, 1), ("<=", 200.0, 1), (">", 200.0, 0), (">=", 200.0, 0), ("==", 200.0, 0), ("!=", 200.0, 1),
    ("<", -200.0, 0), (">", -200.0, 1),
])
def test_compare_to_constant_outside_input_range(op, constant, value):
    r = run(CompareToConstant(op, constant), {"u": sweep(-128, 127)}, 1.0, "fixed", {"u": "int8"})
    assert np.all(r["y"] == value)
    assert r["u"].min() == -128 and r["u"].max() == 127


def test_compare_to_constant_float_and_boolean_inputs():
    r = run(CompareToConstant("<", 0.3), {"u": sweep(-1, 1)}, 1.0)
    np.testing.assert_array_equal(r["y"], (r["u"] < 0.3).astype(float))
    r = run(CompareToConstant(">", 0.5), {"u": Step(0.5, 0.0, 1.0)}, 1.0, "fixed", {"u": "boolean"})
    np.testing.assert_array_equal(r["y"], (r["u"] > 0.5).astype(float))
    assert r["y"][0] == 0 and r["y"][-1] == 1


def test_compare_to_constant_validation():
    with pytest.raises(ParameterError, match="cmp"):
        CompareToConstant("=>", 1.0, name="cmp")
    top = Diagram("m")
    k = top.add(Constant(1.0), "k")
    c = top.add(CompareToConstant("<", float("nan")), "cmp")
    k >> c
    top.log(c.out.y, name="y")
    with pytest.raises(ParameterError, match="m/cmp.*constant"):
        simulate(top, 0.1)


# ===================================================================== Switch
@pytest.mark.parametrize("criterion,ref", [
    (">=", lambda c: c >= Fraction(0.3)),
    (">", lambda c: c > Fraction(0.3)),
    ("!=0", lambda c: c != 0),
])
def test_switch_fixed(criterion, ref):
    control = PiecewiseLinear([0, 0.3, 0.31, 0.6, 0.61, 1], [-0.5, 0.2, 0.0, 0.0, 0.3, 1.0])
    feeds = {"u1": sweep(-2, 2), "u2": control, "u3": sweep(3, -3)}
    types = {"u1": "sfix16_En6", "u2": "sfix16_En8", "u3": "sfix16_En10"}
    r = run(Switch(0.3, criterion), feeds, 1.0, "fixed", types)
    u1, u2, u3 = exact(r, "u1"), exact(r, "u2"), exact(r, "u3")
    # u3 converted to u1's type (sfix16_En6) with floor before selection
    expected = [a if ref(c) else Fraction(int((b * 64) // 1), 64) for a, b, c in zip(u1, u3, u2)]
    assert exact(r, "y") == expected
    assert r.types["y"].name == "sfix16_En6"
    assert any(ref(c) for c in u2) and not all(ref(c) for c in u2)


def test_switch_threshold_is_exact_on_the_control_grid():
    src = PiecewiseLinear([0, 0.5, 0.51, 1], [76 / 256, 76 / 256, 77 / 256, 77 / 256])
    feeds = {"u1": Constant(1.0), "u2": src, "u3": Constant(-1.0)}
    r = run(Switch(0.3, ">="), feeds, 1.0, "fixed", {"u1": "int8", "u2": "sfix16_En8", "u3": "int8"})
    expected = [1.0 if c >= Fraction(0.3) else -1.0 for c in exact(r, "u2")]
    assert list(r["y"]) == expected and expected[0] == -1.0 and expected[-1] == 1.0


def test_switch_float_and_output_type():
    feeds = {"u1": sweep(0, 10), "u2": Pulse(1.0, 0.2, 0.5), "u3": Constant(-7.7)}
    r = run(Switch(criterion="!=0", dtype="int8", rnd="nearest"), feeds, 1.0)
    expected = np.where(r["u2"] != 0, np.floor(r["u1"] + 0.5), np.floor(-7.7 + 0.5))
    np.testing.assert_array_equal(r["y"], expected)
    assert r.types["y"].name == "int8"


def test_switch_validation():
    with pytest.raises(ParameterError, match="sw.*criterion"):
        Switch(0.0, "<", name="sw")
