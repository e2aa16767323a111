"""Math blocks. Expected values come from the equations in the docstrings, evaluated independently
(numpy in double, exact Fractions with a rounding written here for fixed point), applied to the
logged block inputs; never from the code under test."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from mbd.blocks import (Abs, Constant, DataTypeConversion, DeadZone, Divide, Gain, MathFunction, MinMax,
                        PiecewiseLinear, Product, Quantizer, RateLimiter, Relay, Saturation, Sign, Step,
                        Sum, UnitDelay)
from mbd.diagram import Component, Diagram
from mbd.errors import ParameterError, TypeMismatchError
from mbd.simulate import simulate

from support.block_harness import exact, run, sweep
from mbd.types import parse_type


# ===================================================================== harness
def rounded(x: Fraction, rnd: str) -> int:
    """Round an exact rational to an integer (the table of docs/fixed-point.md R3)."""
    fl = math.floor(x)
    r = x - fl
    if r == 0:
        return fl
    if rnd == "floor":
        return fl
    if rnd == "ceiling":
        return fl + 1
    if rnd == "zero":
        return fl + 1 if x < 0 else fl
    if rnd == "nearest":
        return fl + 1 if r >= Fraction(1, 2) else fl
    if rnd == "round":
        return fl + 1 if r > Fraction(1, 2) or (r == Fraction(1, 2) and x > 0) else fl
    if rnd == "convergent":
        return fl + 1 if r > Fraction(1, 2) or (r == Fraction(1, 2) and fl % 2) else fl
    raise AssertionError(rnd)


def to_type(x: Fraction, tname: str, rnd: str = "floor", ovf: str = "saturate") -> Fraction:
    """The real value of ``x`` converted to fixed-point type ``tname``."""
    t = parse_type(tname)
    q = rounded(x * Fraction(2) ** t.frac, rnd)
    lo, hi = t.min_stored, t.max_stored
    if ovf == "saturate":
        q = min(max(q, lo), hi)
    else:
        span = 1 << t.word
        q = (q - lo) % span + lo
    return Fraction(q) / Fraction(2) ** t.frac


def as_float(xs):
    return np.array([float(x) for x in xs])


# ===================================================================== Gain, Sum
def test_gain_fixed_uses_best_precision_parameter():
    r = run(Gain(0.3), {"u": sweep(-4, 4)}, 1.0, "fixed", {"u": "sfix16_En8"})
    # best precision for 0.3 in 16 unsigned bits: the largest f with round(0.3 * 2**f) <= 65535
    f = max(f for f in range(40) if round(Fraction(0.3) * 2**f) <= 65535)
    kq = Fraction(round(Fraction(0.3) * 2**f), 2**f)
    expected = [to_type(kq * u, "sfix16_En8") for u in exact(r, "u")]
    assert exact(r, "y") == expected


def test_gain_precision_loss_diagnostic():
    from mbd.compiler import compile_model

    top = Diagram("m")
    c = top.add(Component("c", 0.1), "c")
    g = c.add(Gain(0.3, param_type="sfix16_En4"), "g")   # 0.3 -> 5/16: 4 % off
    c.inport("u", "sfix16_En8") >> g
    c.log(g.out.y, name="y")          # live: a gain feeding nothing is dead code (its own diagnostic)
    top.connect(top.add(Constant(1.0), "k"), c.inp.u)
    diags = compile_model(top, "fixed").diagnostics
    assert [d.path for d in diags] == ["m/c/g"] and "'k'" in diags[0].message


def test_gain_float_mode_is_ideal():
    r = run(Gain(0.3), {"u": sweep(-4, 4)}, 1.0, "float", {"u": "sfix16_En8"})
    np.testing.assert_array_equal(r["y"], 0.3 * r["u"])


def test_sum_aligns_binary_points_then_converts():
    r = run(Sum("+-"), {"u1": sweep(-3, 3), "u2": sweep(2, -1.7)}, 1.0, "fixed",
            {"u1": "sfix16_En8", "u2": "sfix16_En4"})
    expected = [to_type(a, "sfix16_En8") - to_type(b, "sfix16_En8")
                for a, b in zip(exact(r, "u1"), exact(r, "u2"))]
    assert exact(r, "y") == [to_type(x, "sfix16_En8") for x in expected]


def test_sum_rejects_bad_signs_with_name():
    with pytest.raises(ParameterError, match="adder"):
        Sum("+*", name="adder")


# ===================================================================== Product, Divide
def test_product_two_inputs_exact_then_rounded_once():
    r = run(Product("**"), {"u1": sweep(-3, 3), "u2": sweep(1.3, -2.2)}, 1.0, "fixed",
            {"u1": "sfix16_En8", "u2": "sfix16_En10"})
    expected = [to_type(a * b, "sfix16_En8") for a, b in zip(exact(r, "u1"), exact(r, "u2"))]
    assert exact(r, "y") == expected
    rf = run(Product("**"), {"u1": sweep(-3, 3), "u2": sweep(1.3, -2.2)}, 1.0, "float",
             {"u1": "sfix16_En8", "u2": "sfix16_En10"})
    np.testing.assert_array_equal(rf["y"], rf["u1"] * rf["u2"])


def test_product_three_inputs_rounds_each_step_to_output_type():
    feeds = {"u1": sweep(-2, 2), "u2": Constant(0.7), "u3": Constant(-1.9)}
    types = {"u1": "sfix16_En6", "u2": "sfix16_En12", "u3": "sfix16_En8"}
    r = run(Product("**/", dtype="sfix16_En6", rnd="zero"), feeds, 1.0, "fixed", types)
    expected = []
    for a, b, c in zip(exact(r, "u1"), exact(r, "u2"), exact(r, "u3")):
        p = to_type(a * b, "sfix16_En6", "zero")
        expected.append(to_type(p / c, "sfix16_En6", "zero"))
    assert exact(r, "y") == expected


def test_product_leading_divide_is_reciprocal():
    r = run(Product("/", dtype="sfix16_En8"), {"u1": sweep(0.5, 4)}, 1.0, "fixed", {"u1": "sfix16_En8"})
    assert exact(r, "y") == [to_type(1 / u, "sfix16_En8") for u in exact(r, "u1")]


def test_divide_fixed_rounding_and_division_by_zero():
    feeds = {"u1": sweep(-2, 2), "u2": Step(0.5, 0.0, 0.3)}
    types = {"u1": "sfix16_En8", "u2": "sfix8_En4"}
    r = run(Divide(rnd="nearest"), feeds, 1.0, "fixed", types)
    t = parse_type("sfix16_En8")
    top, bottom = Fraction(t.max_stored, 256), Fraction(t.min_stored, 256)
    expected = []
    for a, b in zip(exact(r, "u1"), exact(r, "u2")):
        if b == 0:
            expected.append(top if a > 0 else bottom if a < 0 else Fraction(0))
        else:
            expected.append(to_type(a / b, "sfix16_En8", "nearest"))
    assert exact(r, "y") == expected
    assert any(b == 0 for b in exact(r, "u2")) and any(b != 0 for b in exact(r, "u2"))


def test_divide_float_is_ieee():
    r = run(Divide(), {"u1": Constant(-3.0), "u2": Step(0.05, 0.0, 4.0)}, 0.1)
    expected = np.where(r["u2"] == 0, -np.inf, -3.0 / np.where(r["u2"] == 0, 1.0, r["u2"]))
    np.testing.assert_array_equal(r["y"], expected)


def test_product_rejects_bad_ops():
    with pytest.raises(ParameterError, match="mul"):
        Product("*+", name="mul")


# ===================================================================== Abs, Sign
def test_abs_saturates_negative_minimum():
    r = run(Abs(), {"u": sweep(-8, 7.9375)}, 1.0, "fixed", {"u": "sfix8_En4"})
    expected = [min(abs(u), Fraction(127, 16)) for u in exact(r, "u")]
    assert exact(r, "y") == expected
    assert exact(r, "u")[0] == -8 and exact(r, "y")[0] == Fraction(127, 16)


def test_abs_wider_output_is_exact():
    r = run(Abs(dtype="sfix16_En4"), {"u": Constant(-8.0)}, 0.05, "fixed", {"u": "sfix8_En4"})
    assert all(y == 8 for y in exact(r, "y"))


@pytest.mark.parametrize("mode", ["float", "fixed"])
def test_sign(mode):
    r = run(Sign(), {"u": PiecewiseLinear([0, 0.1, 0.2, 0.3, 0.4], [-2, -2, 0, 0, 3])}, 0.5, mode,
            {"u": "sfix16_En8"})
    np.testing.assert_array_equal(r["y"], np.sign(r["u"]))
    assert set(np.unique(r["y"])) == {-1.0, 0.0, 1.0}


def test_sign_unsigned_output_saturates_minus_one():
    r = run(Sign(dtype="ufix8"), {"u": sweep(-1, 1)}, 1.0)
    np.testing.assert_array_equal(r["y"], np.where(r["u"] > 0, 1.0, 0.0))


# ===================================================================== MinMax
@pytest.mark.parametrize("kind", ["min", "max"])
def test_minmax_mixed_fixed_types_three_inputs(kind):
    feeds = {"u1": sweep(-2, 2), "u2": Constant(0.49609375), "u3": sweep(1.5, -1.5)}
    types = {"u1": "sfix8_En2", "u2": "sfix16_En8", "u3": "sfix16_En5"}
    r = run(MinMax(kind, 3, rnd="ceiling"), feeds, 1.0, "fixed", types)
    pick = min if kind == "min" else max
    expected = [to_type(pick(a, b, c), "sfix8_En2", "ceiling")
                for a, b, c in zip(exact(r, "u1"), exact(r, "u2"), exact(r, "u3"))]
    assert exact(r, "y") == expected


@pytest.mark.parametrize("n,types", [
    (2, {"u1": "sfix8_En2", "u2": "sfix16_En8"}),
    (3, {"u1": "sfix16_En8", "u2": "sfix16_En8", "u3": "sfix16_En8"}),
])
def test_minmax_fixed_two_paths(n, types):
    srcs = [sweep(-2, 2), sweep(1.7, -1.1), Constant(0.3)]
    feeds = {f"u{i + 1}": srcs[i] for i in range(n)}
    r = run(MinMax("max", n), feeds, 1.0, "fixed", types)
    vals = list(zip(*[exact(r, f"u{i + 1}") for i in range(n)]))
    assert exact(r, "y") == [to_type(max(v), types["u1"]) for v in vals]


def test_minmax_float_mixed_with_fixed():
    r = run(MinMax("min", 3), {"u1": sweep(-2, 2), "u2": Constant(0.25), "u3": sweep(1, -1)}, 1.0)
    np.testing.assert_array_equal(r["y"], np.minimum(np.minimum(r["u1"], r["u2"]), r["u3"]))


def test_minmax_validation():
    with pytest.raises(ParameterError, match="mm"):
        MinMax("median", name="mm")
    with pytest.raises(ParameterError, match="mm"):
        MinMax("min", 0, name="mm")


# ===================================================================== Saturation, DeadZone
@pytest.mark.parametrize("mode", ["float", "fixed"])
def test_saturation(mode):
    r = run(Saturation(-1.3, 0.7), {"u": sweep(-3, 3)}, 1.0, mode, {"u": "sfix16_En4"})
    if mode == "float":
        np.testing.assert_array_equal(r["y"], np.clip(r["u"], -1.3, 0.7))
    else:
        lo, hi = to_type(Fraction(-1.3), "sfix16_En4", "nearest"), to_type(Fraction(0.7), "sfix16_En4", "nearest")
        assert exact(r, "y") == [min(max(u, lo), hi) for u in exact(r, "u")]


def test_saturation_lower_above_upper():
    with pytest.raises(ParameterError, match="sat"):
        Saturation(1.0, -1.0, name="sat")


def dead_zone(u, lo, hi):
    return u - hi if u > hi else u - lo if u < lo else 0


@pytest.mark.parametrize("mode", ["float", "fixed"])
def test_dead_zone(mode):
    r = run(DeadZone(-0.5, 0.75), {"u": sweep(-2, 2)}, 1.0, mode, {"u": "sfix16_En8"})
    if mode == "float":
        np.testing.assert_array_equal(r["y"], [dead_zone(u, -0.5, 0.75) for u in r["u"]])
    else:
        assert exact(r, "y") == [dead_zone(u, Fraction(-1, 2), Fraction(3, 4)) for u in exact(r, "u")]
    assert np.any(r["y"] == 0) and np.any(r["y"] > 0) and np.any(r["y"] < 0)


def test_dead_zone_limits_quantized_to_input_type():
    r = run(DeadZone(-0.3, 0.3, dtype="sfix16_En8"), {"u": sweep(-2, 2)}, 1.0, "fixed", {"u": "sfix8_En2"})
    lo, hi = to_type(Fraction(-0.3), "sfix8_En2", "nearest"), to_type(Fraction(0.3), "sfix8_En2", "nearest")
    assert (lo, hi) == (Fraction(-1, 4), Fraction(1, 4))
    assert exact(r, "y") == [dead_zone(u, lo, hi) for u in exact(r, "u")]


def test_dead_zone_validation():
    with pytest.raises(ParameterError, match="m/blk.*lower <= upper"):
        run(DeadZone(1.0, -1.0), {"u": sweep(-1, 1)}, 0.1)
    with pytest.raises(ParameterError, match="m/c/blk.*upper"):
        run(DeadZone(-1.0, 1000.0), {"u": sweep(-1, 1)}, 0.1, "fixed", {"u": "int8"})


# ===================================================================== RateLimiter
def rate_limit(us, rise, fall, y0):
    out, y = [], y0
    for u in us:
        y = y + min(max(u - y, fall), rise)
        out.append(y)
    return out


def steps_source():
    return PiecewiseLinear([0, 0.3, 0.3001, 1.0, 1.0001, 2.0], [0, 0, 1.0, 1.0, -1.0, -1.0])


def test_rate_limiter_float_in_component():
    r = run(RateLimiter(rising=2.0, falling=-3.0, initial=0.25), {"u": steps_source()}, 2.0, "float",
            {"u": "sfix16_En8"}, period=0.1)
    expected = rate_limit(r["u"], 2.0 * 0.1, -3.0 * 0.1, 0.25)
    np.testing.assert_allclose(r["y"], expected, atol=1e-12)
    # feedthrough: the first output already moves from `initial` toward u[0] = 0
    assert r["y"][0] == pytest.approx(0.0)
    assert r["y"][-1] == pytest.approx(-1.0)


def test_rate_limiter_fixed_quantizes_steps_to_output_type():
    r = run(RateLimiter(rising=1.0, falling=-2.0), {"u": steps_source()}, 2.0, "fixed",
            {"u": "sfix16_En8"}, period=0.1)
    rise = to_type(Fraction(0.1), "sfix16_En8", "nearest")   # 26/256
    fall = to_type(Fraction(-0.2), "sfix16_En8", "nearest")  # -51/256
    assert (rise, fall) == (Fraction(26, 256), Fraction(-51, 256))
    expected = [to_type(y, "sfix16_En8") for y in rate_limit(exact(r, "u"), rise, fall, Fraction(0))]
    assert exact(r, "y") == expected


def test_rate_limiter_explicit_sample_time_at_top_level():
    r = run(RateLimiter(10.0, -10.0, sample_time=0.05), {"u": Step(0.0, 0.0, 1.0)}, 0.5)
    np.testing.assert_allclose(r.time, 0.05 * np.arange(11), atol=1e-12)  # every tick is a hit
    # u = 1 from t = 0; the output may move 10 * 0.05 = 0.5 per sample, from initial 0
    np.testing.assert_allclose(r["y"], np.minimum(0.5 * np.arange(1, 12), 1.0), atol=1e-12)


@pytest.mark.parametrize("kwargs,match", [
    (dict(rising=-1.0, falling=-1.0), "rising"),
    (dict(rising=1.0, falling=1.0), "falling"),
])
def test_rate_limiter_slew_sign_validation(kwargs, match):
    with pytest.raises(ParameterError, match=f"m/c/blk.*{match}"):
        run(RateLimiter(**kwargs), {"u": sweep(0, 1)}, 0.1, "float", {"u": "double"})


def test_rate_limiter_needs_a_discrete_rate():
    with pytest.raises(ParameterError, match="m/blk.*discrete"):
        run(RateLimiter(1.0, -1.0), {"u": sweep(0, 1)}, 0.1)
    with pytest.raises(ParameterError, match="m/blk.*discrete"):
        run(RateLimiter(1.0, -1.0, sample_time=0), {"u": sweep(0, 1)}, 0.1)


def test_rate_limiter_inherits_a_discrete_rate_from_its_input():
    src = PiecewiseLinear([0.0, 0.2, 0.2001, 1.0], [0.0, 0.0, 2.0, 2.0], sample_time=0.1)
    r = run(RateLimiter(5.0, -5.0), {"u": src}, 1.0)
    np.testing.assert_allclose(r.time, 0.1 * np.arange(11), atol=1e-12)
    np.testing.assert_allclose(r["y"], rate_limit(r["u"], 0.5, -0.5, 0.0), atol=1e-12)
    assert r["y"][-1] == pytest.approx(2.0) and r["y"][3] == pytest.approx(0.5)


def test_rate_limiter_reports_lossy_steps():
    from mbd.compiler import compile_model

    top = Diagram("m")
    c = top.add(Component("c", 0.1), "c")
    rl = c.add(RateLimiter(1.0, -1.0), "rl")
    c.inport("u", "sfix16_En8") >> rl
    top.connect(top.add(Constant(1.0), "k"), c.inp.u)
    diags = compile_model(top, "fixed").diagnostics
    # 0.1 on a 2**-8 grid is 26/256: a relative error of 1.6 %
    assert any(d.path == "m/c/rl" and "rising * Ts" in d.message for d in diags)


def test_rate_limiter_step_that_quantizes_to_zero():
    with pytest.raises(ParameterError, match="m/c/blk.*quantizes to 0"):
        run(RateLimiter(1.0, -1.0), {"u": sweep(0, 1)}, 0.1, "fixed", {"u": "sfix16_En2"}, period=0.01)


# ===================================================================== Relay
def relay(us, on_pt, off_pt, on_v, off_v):
    out, on = [], False
    for u in us:
        if u >= on_pt:
            on = True
        elif u <= off_pt:
            on = False
        out.append(on_v if on else off_v)
    return out


def triangle():
    return PiecewiseLinear([0, 0.5, 1.0, 1.5, 2.0], [-1, 1, -1, 1, -1])


@pytest.mark.parametrize("mode", ["float", "fixed"])
def test_relay_hysteresis(mode):
    r = run(Relay(0.3, -0.2, on_value=5.0, off_value=-2.0), {"u": triangle()}, 2.0, mode,
            {"u": "sfix16_En8"}, period=0.01)
    if mode == "float":
        np.testing.assert_array_equal(r["y"], relay(r["u"], 0.3, -0.2, 5.0, -2.0))
    else:
        # exact comparisons with the real points (0.3 and -0.2 are not on the 2**-8 grid)
        assert exact(r, "y") == relay(exact(r, "u"), Fraction(0.3), Fraction(-0.2), 5, -2)
    assert set(r["y"]) == {5.0, -2.0}


def test_relay_exact_threshold_between_grid_points():
    # u steps through 0.296875 (76/256) and 0.30078125 (77/256): only the second is >= 0.3
    src = PiecewiseLinear([0, 0.1, 0.1001, 1.0], [76 / 256, 76 / 256, 77 / 256, 77 / 256])
    r = run(Relay(0.3, 0.0), {"u": src}, 0.3, "fixed", {"u": "sfix16_En8"}, period=0.05)
    expected = [1 if u >= Fraction(0.3) else 0 for u in exact(r, "u")]
    assert list(r["y"]) == expected and expected[0] == 0 and expected[-1] == 1


def test_relay_state_order_output_uses_current_input():
    # at the very first sample the output already reflects u[0] >= on_point (feedthrough), and
    # between the points it keeps the previous decision (the state, initially off)
    src = PiecewiseLinear([0, 0.1, 0.1001, 1], [0.0, 0.0, 1.0, 1.0])
    r = run(Relay(0.5, -0.5), {"u": Constant(1.0)}, 0.1, "float", {"u": "double"}, period=0.05)
    assert list(r["y"]) == [1.0, 1.0, 1.0]
    r = run(Relay(0.5, -0.5), {"u": src}, 0.3, "float", {"u": "double"}, period=0.05)
    assert list(r["y"]) == relay(r["u"], 0.5, -0.5, 1.0, 0.0)


def test_relay_inherits_a_discrete_rate_at_top_level():
    src = PiecewiseLinear([0, 0.5, 1.0], [-1, 1, -1], sample_time=0.05)
    r = run(Relay(0.5, -0.5), {"u": src}, 1.0)
    np.testing.assert_array_equal(r["y"], relay(r["u"], 0.5, -0.5, 1.0, 0.0))
    assert r["y"].max() == 1.0


def test_relay_validation():
    with pytest.raises(ParameterError, match="m/c/blk.*on_point >= off_point"):
        run(Relay(-1.0, 1.0), {"u": sweep(0, 1)}, 0.1, "float", {"u": "double"})
    with pytest.raises(ParameterError, match="m/blk.*discrete"):
        run(Relay(1.0, -1.0), {"u": sweep(0, 1)}, 0.1)
    with pytest.raises(ParameterError, match="m/c/blk.*on_value"):
        run(Relay(1.0, -1.0, on_value=1000.0), {"u": sweep(0, 1)}, 0.1, "fixed", {"u": "int8"})


# ===================================================================== Quantizer
def round_half_away(x: Fraction) -> int:
    n = math.floor(abs(x) + Fraction(1, 2))
    return n if x >= 0 else -n


def test_quantizer_float_round_half_away_from_zero():
    r = run(Quantizer(0.25), {"u": sweep(-1.3, 1.3)}, 1.0)
    expected = [float(Fraction(0.25) * round_half_away(Fraction(u) / Fraction(0.25))) for u in r["u"]]
    np.testing.assert_array_equal(r["y"], expected)


@pytest.mark.parametrize("u,y", [(0.125, 0.25), (-0.125, -0.25), (0.375, 0.5), (-0.375, -0.5), (0.1, 0.0)])
def test_quantizer_ties(u, y):
    r = run(Quantizer(0.25), {"u": Constant(u)}, 0.01)
    assert np.all(r["y"] == y)


def test_quantizer_fixed_exact():
    r = run(Quantizer(0.1), {"u": sweep(-3, 3)}, 1.0, "fixed", {"u": "sfix16_En8"})
    f = max(f for f in range(40) if round(Fraction(0.1) * 2**f) <= 65535)
    q = Fraction(round(Fraction(0.1) * 2**f), 2**f)
    expected = [to_type(q * round_half_away(u / q), "sfix16_En8") for u in exact(r, "u")]
    assert exact(r, "y") == expected


def test_quantizer_fixed_ties_to_integer_grid():
    r = run(Quantizer(2.0, dtype="int16"), {"u": sweep(-5, 5)}, 1.0, "fixed", {"u": "sfix16_En8"})
    expected = [2 * round_half_away(u / 2) for u in exact(r, "u")]
    assert exact(r, "y") == expected
    r = run(Quantizer(2.0, dtype="int16"), {"u": PiecewiseLinear([0, 0.5, 0.51, 1], [1, 1, -3, -3])}, 1.0,
            "fixed", {"u": "sfix16_En8"})
    assert set(r["y"]) == {2.0, -4.0}  # ties 1/2 -> 1 and -3/2 -> -2 intervals, away from zero


def test_quantizer_validation():
    with pytest.raises(ParameterError, match="m/blk.*positive"):
        run(Quantizer(0.0), {"u": sweep(0, 1)}, 0.1)
    with pytest.raises(ParameterError, match="m/c/blk.*32 bits"):
        run(Quantizer(2.0**-10, param_type="ufix16_En16"), {"u": sweep(0, 1)}, 0.1, "fixed", {"u": "int32"})


# ===================================================================== DataTypeConversion
@pytest.mark.parametrize("rnd", ["floor", "ceiling", "zero", "nearest", "round", "convergent"])
def test_data_type_conversion_rounding(rnd):
    r = run(DataTypeConversion("sfix8_En2", rnd=rnd), {"u": sweep(-3, 3)}, 1.0)
    expected = [to_type(Fraction(u), "sfix8_En2", rnd) for u in r["u"]]
    assert list(r["y"]) == [float(x) for x in expected]


@pytest.mark.parametrize("ovf", ["saturate", "wrap"])
def test_data_type_conversion_overflow(ovf):
    r = run(DataTypeConversion("int8", ovf=ovf), {"u": sweep(-300, 300)}, 1.0)
    expected = [to_type(Fraction(u), "int8", "floor", ovf) for u in r["u"]]
    assert list(r["y"]) == [float(x) for x in expected]


def test_data_type_conversion_resolves_a_type_mismatch():
    def build(convert: bool):
        top = Diagram("m")
        s = top.add(Constant(1.7), "k")
        d = top.add(UnitDelay(dtype="int16", sample_time=0.1), "d")
        if convert:
            cv = top.add(DataTypeConversion("int16", rnd="nearest"), "cv")
            s >> cv >> d
        else:
            s >> d
        top.log(d.out.y, name="y")
        return top

    with pytest.raises(TypeMismatchError, match="DataTypeConversion"):
        simulate(build(False), 0.2)
    r = simulate(build(True), 0.2)
    assert list(r["y"]) == [0.0, 2.0, 2.0]


def test_data_type_conversion_needs_dtype():
    with pytest.raises(ParameterError, match="dtc"):
        DataTypeConversion(None, name="dtc")


# ===================================================================== MathFunction
@pytest.mark.parametrize("func,ref,lo,hi", [
    ("sqrt", np.sqrt, 0.0, 4.0), ("exp", np.exp, -2.0, 2.0), ("log", np.log, 0.1, 5.0),
    ("sin", np.sin, -3.0, 3.0), ("cos", np.cos, -3.0, 3.0), ("tanh", np.tanh, -3.0, 3.0),
])
def test_math_function_unary(func, ref, lo, hi):
    r = run(MathFunction(func), {"u": sweep(lo, hi)}, 1.0)
    np.testing.assert_allclose(r["y"], ref(r["u"]), rtol=1e-14, atol=1e-15)
    assert r.types["y"].name == "double"


@pytest.mark.parametrize("func,ref", [("atan2", np.arctan2), ("pow", np.power)])
def test_math_function_binary(func, ref):
    r = run(MathFunction(func), {"u1": sweep(0.5, 3.0), "u2": sweep(-2.0, 2.0)}, 1.0)
    np.testing.assert_allclose(r["y"], ref(r["u1"], r["u2"]), rtol=1e-14)


def test_math_function_edge_values_are_c99():
    r = run(MathFunction("sqrt"), {"u": Constant(-1.0)}, 0.0)
    assert np.isnan(r["y"]).all()
    r = run(MathFunction("log"), {"u": Constant(-1.0)}, 0.0)
    assert np.isnan(r["y"]).all()


def test_math_function_log_of_zero_is_minus_infinity():
    r = run(MathFunction("log"), {"u": Constant(0.0)}, 0.0)
    assert (r["y"] == -np.inf).all()




def test_math_function_fixed_input_runs_in_double():
    r = run(MathFunction("sqrt"), {"u": sweep(0, 4)}, 1.0, "fixed", {"u": "ufix16_En8"})
    assert r.types["y"].name == "double"
    np.testing.assert_array_equal(r["y"], np.sqrt(r["u"]))


def test_math_function_fixed_output_type():
    r = run(MathFunction("sqrt", dtype="ufix16_En8"), {"u": sweep(0, 4)}, 1.0, "fixed", {"u": "ufix16_En8"})
    assert r.types["y"].name == "ufix16_En8"
    np.testing.assert_array_equal(r["y"], np.floor(np.sqrt(r["u"]) * 256) / 256)


def test_math_function_single_stays_single():
    r = run(MathFunction("exp"), {"u": sweep(-1, 1)}, 1.0, "fixed", {"u": "single"})
    assert r.types["y"].name == "single"
    # evaluated in double on the single inputs, rounded once to binary32
    expected = np.exp(r["u"]).astype(np.float32).astype(np.float64)
    np.testing.assert_array_equal(r["y"], expected)
    assert np.all(r["u"] == r["u"].astype(np.float32))


def test_math_function_unknown():
    with pytest.raises(ParameterError, match="f1.*unknown math function"):
        MathFunction("erf", name="f1")



def test_saturation_limits_outside_the_output_type_are_an_error():
    from mbd.compiler import compile_model
    from mbd.diagram import Diagram
    from mbd.errors import ParameterError
    d = Diagram("top")
    sat = d.add(Saturation(-1000.0, 1000.0, dtype="int8"), "sat")
    d.connect(d.add(Constant(5.0, dtype="int8"), "c"), sat)
    with pytest.raises(ParameterError, match=r"top/sat: parameter 'lower': value -1000.0 is not representable in int8"):
        compile_model(d)
