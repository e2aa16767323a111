"""Sample periods and offsets are exact rationals (docs/simulation.md, "Time"): a period written
``0.3`` and one computed as ``3 * 0.1`` (the float 0.30000000000000004) are one rate, everywhere
the compiler compares rates: equality and hashing of SampleTime, rate resolution, the rate list,
the sort (slow-to-fast rate transitions) and the RateTransition checks.

Expected values come from exact fractions (``fractions.Fraction`` of the decimal the period was
written from) and from the documented hold semantics, never from the compiler's own output."""
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mbd.block import SampleTime, as_sample_time, discrete
from mbd.blocks import Constant, Ramp, RateTransition, Sum, UnitDelay, ZeroOrderHold
from mbd.compiler import Rate, compile_model
from mbd.diagram import Diagram
from mbd.errors import ParameterError
from mbd.simulate import simulate

# the float the expression gives differs from the literal: that is the whole point of these tests
assert 3 * 0.1 != 0.3 and 0.1 + 0.2 != 0.3


def test_zoh_at_0p3_feeds_a_unit_delay_at_3_times_0p1_without_a_rate_conflict():
    d = Diagram("m")
    ramp = d.add(Ramp(slope=1.0), "ramp")                # y = t (continuous source)
    zoh = d.add(ZeroOrderHold(sample_time=0.3), "zoh")
    z = d.add(UnitDelay(0.0, sample_time=3 * 0.1), "z")
    d.connect(ramp, zoh)
    d.connect(zoh, z)
    d.log(zoh.out.y, name="zoh")
    d.log(z.out.y, name="z")
    p = compile_model(d)
    assert p.rates == [discrete(Fraction(3, 10))] and p.base_tick == Fraction(3, 10)
    r = simulate(d, 3.0)
    k = np.arange(11)
    exact = np.array([float(Fraction(3, 10) * i) for i in k])      # t_k = 3k/10
    np.testing.assert_allclose(r["zoh"], exact, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["z"], np.concatenate([[0.0], exact[:-1]]), rtol=0, atol=1e-12)


def test_zoh_at_3_times_0p1_into_a_rate_transition_at_0p3_is_same_rate_not_slow_to_fast():
    # Same rate: the rate transition is a pass-through ordered after its driver, so it outputs the
    # hold's value of the same tick. Treated as slow-to-fast it would run first and be one
    # period late (0, t_0, t_1, ...).
    d = Diagram("m")
    ramp = d.add(Ramp(slope=1.0), "ramp")
    zoh = d.add(ZeroOrderHold(sample_time=3 * 0.1), "zoh")
    rt = d.add(RateTransition(0.3), "rt")
    d.connect(ramp, zoh)
    d.connect(zoh, rt)
    d.log(rt.out.y, name="rt")
    r = simulate(d, 3.0)
    exact = np.array([float(Fraction(3, 10) * i) for i in range(11)])
    np.testing.assert_allclose(r["rt"], exact, rtol=0, atol=1e-12)


def test_holds_at_0p3_and_3_times_0p1_are_one_rate_group():
    d = Diagram("m")
    ramp = d.add(Ramp(slope=1.0), "ramp")
    a = d.add(ZeroOrderHold(sample_time=0.3), "a")
    b = d.add(ZeroOrderHold(sample_time=3 * 0.1), "b")
    s = d.add(Sum("+-"), "s")                    # inherits: one rate from both inputs
    d.connect(ramp, a)
    d.connect(ramp, b)
    d.connect(a, s.inp.u1)
    d.connect(b, s.inp.u2)
    d.log(s.out.y, name="diff")
    p = compile_model(d)
    assert len(p.rates) == 1
    assert {c.rate for c in p.blocks if c.path in ("m/a", "m/b", "m/s")} == {Rate.discrete(0)}
    assert p.rate_ticks(p.rates[0]) == (1, 0)
    np.testing.assert_array_equal(simulate(d, 0.9)["diff"], np.zeros(4))


def test_sample_time_equality_hash_and_order_are_on_exact_fractions():
    assert discrete(0.3) == discrete(3 * 0.1) == discrete(0.1 + 0.2) == discrete(Fraction(3, 10))
    assert hash(discrete(0.3)) == hash(discrete(3 * 0.1))
    assert len({discrete(0.3), discrete(3 * 0.1), as_sample_time(0.1 + 0.2)}) == 1
    assert discrete(0.3, 0.1) == discrete(3 * 0.1, 0.3 - 0.2)
    assert discrete(0.3) != discrete(0.3, 0.1)
    assert discrete(3 * 0.1).period == 0.3            # the float nearest 3/10
    assert discrete(3 * 0.1).exact_period == Fraction(3, 10)
    assert discrete(0.3).rank() == discrete(3 * 0.1).rank() < discrete(0.31).rank()
    assert SampleTime("continuous") != discrete(0.3)
    import dataclasses
    import pickle
    assert dataclasses.replace(discrete(0.3), exact_offset=Fraction(1, 10)) == discrete(0.3, 0.1)
    assert pickle.loads(pickle.dumps(discrete(3 * 0.1, 0.1))) == discrete(0.3, 0.1)
    with pytest.raises(ParameterError, match="positive period"):
        discrete(0.0)
    with pytest.raises(ParameterError, match="offset"):
        discrete(0.3, 3 * 0.1)                       # offset == period exactly: out of [0, period)


# decimals with at most 3 fraction digits, written as a float literal would be
_decimal = st.integers(min_value=1, max_value=20_000).map(lambda n: Fraction(n, 1000))


def _as_float_sum(x: Fraction, parts: int) -> float:
    """``x`` computed as a float sum of ``parts`` decimal floats (rounding on every addition)."""
    piece = x / parts
    if (piece * 1000).denominator != 1:
        return float(x)
    total = 0.0
    for _ in range(parts):
        total += float(piece)
    return total


@settings(max_examples=60, deadline=None)
@given(a=_decimal, n=st.integers(min_value=1, max_value=50), parts=st.integers(min_value=1, max_value=7))
def test_a_period_written_as_sums_and_products_of_decimals_is_one_exact_rate(a, n, parts):
    exact = a * n                                    # the period meant, in seconds
    as_product = float(a) * n                        # e.g. 3 * 0.1
    as_sum = _as_float_sum(exact, parts)             # e.g. 0.1 + 0.1 + 0.1
    literal = float(exact)                           # e.g. 0.3
    times = {discrete(x) for x in (as_product, as_sum, literal, exact)}
    assert times == {discrete(exact)} and next(iter(times)).exact_period == exact
    d = Diagram("m")
    ramp = d.add(Ramp(slope=1.0), "ramp")
    zoh = d.add(ZeroOrderHold(sample_time=as_product), "zoh")
    z = d.add(UnitDelay(0.0, sample_time=as_sum), "z")
    rt = d.add(RateTransition(literal), "rt")
    d.connect(ramp, zoh)
    d.connect(zoh, z)
    d.connect(zoh, rt)
    d.log(z.out.y, name="z")
    d.log(rt.out.y, name="rt")
    p = compile_model(d)
    assert p.rates == [discrete(exact)] and p.base_tick == exact
    order = [c.path for c in p.blocks]
    assert order.index("m/zoh") < order.index("m/rt")   # same rate: ordered by feedthrough


def test_a_real_rate_change_still_needs_a_rate_transition():
    from mbd.errors import SampleTimeError
    d = Diagram("m")
    c = d.add(Constant(1.0), "c")
    zoh = d.add(ZeroOrderHold(sample_time=0.3), "zoh")
    z = d.add(UnitDelay(0.0, sample_time=0.3 + 1e-3), "z")
    d.connect(c, zoh)
    d.connect(zoh, z)
    with pytest.raises(SampleTimeError, match="m/z"):
        compile_model(d)


def test_replace_changes_a_sample_time_exactly_or_refuses():
    import dataclasses

    ts = discrete(0.02)
    assert dataclasses.replace(ts, exact_offset=Fraction(1, 100)) == discrete(0.02, 0.01)
    # the float keyword beside the exact field replace() passes along would be ignored: refused
    with pytest.raises(ParameterError, match="offset given twice"):
        dataclasses.replace(ts, offset=0.01)
    assert SampleTime("discrete", 0.02, exact_period=Fraction(1, 50)) == ts   # the same value twice


@pytest.mark.parametrize("seconds", [1.0000000001, 1.5e-9, 2.0 + 3e-11])
def test_a_period_that_is_no_short_fraction_is_refused_not_changed(seconds):
    # limit_denominator(10**9) would quietly make 1.0000000001 s one second
    with pytest.raises(ParameterError, match="not a fraction of a second"):
        discrete(seconds)
    assert discrete(Fraction(10000000001, 10**10)).exact_period == Fraction(10000000001, 10**10)
