"""Fixed-point diagnostics of MIL (mbd.diagnostics): saturation, wrap, division by zero and
precision loss, reported in SimResult.diagnostics and as warnings.

Expected counts, times and worst values are computed here from the input signals and the type
ranges (exact Fractions, the rounding of docs/fixed-point.md R3 written out), never read from the
code under test; the pre-overflow rules are checked against mbd.fixpt's own closures."""
from __future__ import annotations

import math
import random
import warnings
from fractions import Fraction

import pytest

from mbd import fixpt
from mbd.blocks import Constant, Divide, Gain, PiecewiseLinear, Ramp, Sum
from mbd.diagnostics import DiagnosticKind, DiagnosticsConfig, pre_overflow
from mbd.diagram import Component, Diagram
from mbd.errors import (DivisionByZeroWarning, FixedPointDiagnosticError, FixedPointWarning, ParameterError,
                        PrecisionLossWarning, SaturationWarning, SimulationError, WrapWarning)
from mbd.simulate import Simulator, simulate
from mbd.types import parse_type

PERIOD = 0.01
T_END = 2.0
TICKS = [Fraction(k, 100) for k in range(int(T_END / PERIOD) + 1)]


def nearest(x: Fraction) -> int:
    """round(x), ties toward +inf (R3 ``nearest``)."""
    return math.floor(x + Fraction(1, 2))


def inport_model(source, dtype: str = "sfix16_En12") -> Diagram:
    d = Diagram("m")
    c = d.add(Component("c", PERIOD), "c")
    u = c.inport("u", dtype)
    g = c.add(Gain(1.0, param_type="sfix16_En12", dtype=dtype), "g")
    c.connect(u, g)
    c.connect(g, c.outport("y", dtype))
    d.connect(d.add(source, "src"), c.inp.u, name="u")
    d.name_signal(c.out.y, "y")
    d.log("u", "y")
    return d


def by_kind(res, kind):
    return [d for d in res.diagnostics if d.kind == kind]


# ===================================================================== saturation
def test_inport_saturating_1000_is_reported_with_count_and_worst_value():
    # a ramp to 1000 at 2 s into sfix16_En12 (range [-8, 8 - 2**-12]); the inport converts with
    # nearest rounding: a tick saturates when round(u * 4096) > 32767
    res = simulate(inport_model(Ramp(slope=500.0)), T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    u = [Fraction(500.0 * float(t)) for t in TICKS]          # the ramp in double, as logged
    over = [t for t, x in zip(TICKS, u) if nearest(x * 4096) > 32767]
    (d,) = by_kind(res, DiagnosticKind.SATURATION)
    assert d.block_path == "m/c/u" and d.type == "sfix16_En12" and d.op == "convert"
    assert d.count == len(over) == 199
    assert d.first_time == pytest.approx(float(over[0]))
    assert d.worst == float(max(u)) == 1000.0
    assert "m/c/u" in d.message and "1000" in d.message
    # the gain behind it saw only in-range values (its input is the saturated inport)
    assert [x.block_path for x in res.diagnostics] == ["m/c/u"]


def test_constant_1000_on_an_inport_counts_every_hit():
    res = simulate(inport_model(Constant(1000.0)), T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    (d,) = res.diagnostics
    # the inport converts at every hit of the 10 ms component: 0, 0.01, ..., 2.0
    assert (d.kind, d.block_path, d.count, d.first_time, d.worst) == \
        (DiagnosticKind.SATURATION, "m/c/u", len(TICKS), 0.0, 1000.0)


def test_a_result_at_the_limit_is_not_a_saturation():
    # 8 - 2**-12 is the largest sfix16_En12 value: exactly representable, so nothing saturates
    top = float(Fraction(32767, 4096))
    res = simulate(inport_model(Constant(top)), T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    assert res.diagnostics == []


def test_negative_saturation_worst_is_the_most_negative():
    src = PiecewiseLinear([0.0, 1.0, 2.0], [0.0, -30.0, -9.0])
    res = simulate(inport_model(src), T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    logged = [Fraction(float(x)) for x in res["u"]]
    # the inport's limit is -8: a value below -8 - 2**-13 rounds below -32768
    under = [x for x in logged if nearest(x * 4096) < -32768]
    (d,) = res.diagnostics
    assert d.count == len(under) and d.worst == float(min(under)) == -30.0


# ===================================================================== wrap
def test_wrap_events_count_only_changed_values():
    d = Diagram("m")
    c = d.add(Component("c", PERIOD), "c")
    a, b = c.inport("a", "int8"), c.inport("b", "int8")
    s = c.add(Sum("++", dtype="int8", ovf="wrap"), "sum")
    c.connect(a, s.inp.u1)
    c.connect(b, s.inp.u2)
    c.connect(s, c.outport("y", "int8"))
    d.connect(d.add(Ramp(slope=50.0, dtype="int8"), "ra"), c.inp.a, name="a")   # 0 .. 100
    d.connect(d.add(Constant(60.0, dtype="int8"), "kb"), c.inp.b, name="b")
    d.name_signal(c.out.y, "y")
    d.log("a", "b", "y")
    res = simulate(d, T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    sums = [int(x) + 60 for x in res["a"]]
    wrapped = [x for x in sums if not -128 <= x <= 127]
    (w,) = by_kind(res, DiagnosticKind.WRAP)
    assert w.block_path == "m/c/sum" and w.signal == "y" and w.type == "int8"
    assert w.count == len(wrapped) and w.worst == max(wrapped) == 160
    # the wrapped values are what the op computed: (x + 128) mod 256 - 128
    assert [int(v) for v in res["y"]] == [(x + 128) % 256 - 128 for x in sums]
    assert not by_kind(res, DiagnosticKind.SATURATION)


# ===================================================================== division by zero
def test_division_by_zero_is_counted():
    d = Diagram("m")
    c = d.add(Component("c", PERIOD), "c")
    n, q = c.inport("n", "sfix16_En8"), c.inport("q", "sfix16_En8")
    div = c.add(Divide(dtype="sfix16_En8"), "div")
    c.connect(n, div.inp.u1)
    c.connect(q, div.inp.u2)
    c.connect(div, c.outport("y", "sfix16_En8"))
    d.connect(d.add(Constant(1.0), "one"), c.inp.n, name="n")
    # the divisor is 0 until 0.5 s, then 2
    d.connect(d.add(PiecewiseLinear([0.0, 0.5, 0.5001, 2.0], [0.0, 0.0, 2.0, 2.0]), "den"), c.inp.q, name="q")
    d.name_signal(c.out.y, "y")
    d.log("q", "y")
    res = simulate(d, T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    zeros = [t for t, x in zip(TICKS, res["q"]) if nearest(Fraction(float(x)) * 256) == 0]
    (z,) = by_kind(res, DiagnosticKind.DIVISION_BY_ZERO)
    assert z.block_path == "m/c/div" and z.count == len(zeros) == 51 and z.first_time == 0.0
    assert z.worst is None
    # 1/0 gives the maximum of the type (R8), which is not also reported as a saturation
    assert not by_kind(res, DiagnosticKind.SATURATION)


# ===================================================================== precision loss
def gain_model(value: float, ptype: str) -> Diagram:
    d = Diagram("m")
    c = d.add(Component("c", PERIOD), "c")
    g = c.add(Gain(value, param_type=ptype, dtype="sfix16_En8"), "g")
    c.connect(c.inport("u", "sfix16_En8"), g)
    c.connect(g, c.outport("y", "sfix16_En8"))
    d.connect(d.add(Constant(1.0), "one"), c.inp.u)
    d.name_signal(c.out.y, "y")
    d.log("y")
    return d


def test_parameter_precision_loss_with_its_relative_error():
    # 0.1 in ufix8_En4: 0.1 * 16 = 1.6 rounds to 2, i.e. 0.125; relative error 0.025 / 0.1 = 0.25
    res = simulate(gain_model(0.1, "ufix8_En4"), 0.1, mode="fixed", dt=PERIOD, diagnostics="record")
    (p,) = by_kind(res, DiagnosticKind.PRECISION_LOSS)
    assert p.block_path == "m/c/g" and p.type == "ufix8_En4"
    assert p.value == 0.1 and p.worst == 0.125
    assert p.relative_error == pytest.approx(0.25, rel=1e-12)
    assert "0.1" in p.message and "0.125" in p.message


def test_precision_threshold_is_configurable():
    cfg = {"precision_tolerance": 0.3}     # 0.25 is below it
    res = simulate(gain_model(0.1, "ufix8_En4"), 0.1, mode="fixed", dt=PERIOD, diagnostics={**cfg, "default": "record"})
    assert not by_kind(res, DiagnosticKind.PRECISION_LOSS)
    res = simulate(gain_model(0.1, "ufix8_En4"), 0.1, mode="fixed", dt=PERIOD,
                   diagnostics={"precision_tolerance": 0.2, "default": "record"})
    assert by_kind(res, DiagnosticKind.PRECISION_LOSS)
    # the default threshold: one LSB relative to full scale, 2**-16 for ufix16. 0.1 in ufix16_En19
    # is 52428.8 LSBs, stored 52429: relative error 0.2 / 52428.8 = 3.8e-6 < 2**-16, not reported;
    # in ufix16_En16 it is 6553.6, stored 6554: 0.4 / 6553.6 = 6.1e-5 > 2**-16, reported
    res = simulate(gain_model(0.1, "ufix16_En19"), 0.1, mode="fixed", dt=PERIOD, diagnostics="record")
    assert not by_kind(res, DiagnosticKind.PRECISION_LOSS)
    res = simulate(gain_model(0.1, "ufix16_En16"), 0.1, mode="fixed", dt=PERIOD, diagnostics="record")
    (p,) = by_kind(res, DiagnosticKind.PRECISION_LOSS)
    assert p.relative_error == pytest.approx(0.4 / 6553.6, rel=1e-9)


# ===================================================================== actions
def test_warnings_have_the_kind_category():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(inport_model(Ramp(slope=500.0)), T_END, mode="fixed", dt=PERIOD)   # default: warn
    sat = [w for w in caught if issubclass(w.category, FixedPointWarning)]
    assert [w.category for w in sat] == [SaturationWarning]
    assert sat[0].message.diagnostic == res.diagnostics[0]
    assert "m/c/u" in str(sat[0].message)
    assert issubclass(WrapWarning, FixedPointWarning) and issubclass(DivisionByZeroWarning, FixedPointWarning)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        simulate(gain_model(0.1, "ufix8_En4"), 0.1, mode="fixed", dt=PERIOD)
    assert [w.category for w in caught if issubclass(w.category, FixedPointWarning)] == [PrecisionLossWarning]


def test_record_gives_no_warning_and_off_gives_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = simulate(inport_model(Ramp(slope=500.0)), T_END, mode="fixed", dt=PERIOD, diagnostics="record")
        assert res.diagnostics
        off = Simulator(inport_model(Ramp(slope=500.0)), "fixed", dt=PERIOD, diagnostics="off")
        assert off.run(T_END).diagnostics == [] and off.monitor is None


def test_error_mode_stops_at_the_first_event():
    with pytest.raises(FixedPointDiagnosticError) as e:
        simulate(inport_model(Ramp(slope=500.0)), T_END, mode="fixed", dt=PERIOD, diagnostics="error")
    assert e.value.block_path == "m/c/u" and e.value.diagnostic.first_time == pytest.approx(0.02)
    assert e.value.diagnostic.count == 1 and isinstance(e.value, SimulationError)
    with pytest.raises(FixedPointDiagnosticError) as e:
        Simulator(gain_model(0.1, "ufix8_En4"), "fixed", dt=PERIOD, diagnostics={"precision_loss": "error"})
    assert e.value.block_path == "m/c/g"


def test_per_kind_actions_and_bad_config():
    cfg = DiagnosticsConfig.of({"saturation": "off", "wrap": "error"})
    assert cfg.action("saturation") == "off" and cfg.action("wrap") == "error" and cfg.action("precision_loss") == "warn"
    res = simulate(inport_model(Ramp(slope=500.0)), T_END, mode="fixed", dt=PERIOD,
                   diagnostics={"saturation": "off", "default": "record"})
    assert res.diagnostics == []
    with pytest.raises(ParameterError, match="saturaton"):
        DiagnosticsConfig.of({"saturaton": "warn"})
    with pytest.raises(ParameterError, match="'loud'"):
        DiagnosticsConfig.of("loud")


def test_a_bad_action_names_diagnostics_once_and_the_key():
    # the whole message, as simulate() raises it: "diagnostics" said once, then the key at fault
    choices = "expected one of off, record, warn, error"
    with pytest.raises(ParameterError) as e:
        simulate(inport_model(Ramp(slope=500.0)), T_END, mode="fixed", dt=PERIOD, diagnostics="bogus")
    assert str(e.value) == f"diagnostics: unknown action 'bogus'; {choices}" and e.value.field == "diagnostics"
    with pytest.raises(ParameterError) as e:
        DiagnosticsConfig.of({"wrap": "bogus"})
    assert str(e.value) == f"diagnostics: wrap: unknown action 'bogus'; {choices}" and e.value.field == "wrap"
    with pytest.raises(ParameterError) as e:
        DiagnosticsConfig.of({"default": ["warn"]})     # unhashable: still the message, not a TypeError
    assert str(e.value) == f"diagnostics: default: unknown action ['warn']; {choices}"


def test_repeated_runs_count_afresh():
    sim = Simulator(inport_model(Ramp(slope=500.0)), "fixed", dt=PERIOD, diagnostics="record")
    first, second = sim.run(T_END).diagnostics, sim.run(T_END).diagnostics
    assert first == second and first[0].count == 199


# ===================================================================== the pre-overflow rule against mbd.fixpt
TYPES = ["sfix8_En2", "ufix8_En4", "sfix16_En8", "int8", "ufix4", "sfix12_E1"]
BINARY = {"add": fixpt.adder, "sub": fixpt.subtracter, "mul": fixpt.multiplier, "div": fixpt.divider,
          "min": fixpt.minimum, "max": fixpt.maximum}


@pytest.mark.parametrize("rnd", ["floor", "nearest", "convergent", "zero"])
def test_pre_overflow_then_saturate_or_wrap_is_fixpt(rnd):
    rng = random.Random(11)
    for _ in range(400):
        ta, tb, to = (parse_type(rng.choice(TYPES)) for _ in range(3))
        a = rng.randint(ta.min_stored, ta.max_stored)
        b = rng.randint(tb.min_stored, tb.max_stored)
        for kind, factory in BINARY.items():
            if kind == "div" and b == 0:
                continue
            x = pre_overflow(kind, (ta, tb), to, rnd)(a, b)
            assert factory(ta, tb, to, rnd, "saturate")(a, b) == fixpt.saturate(x, to), (kind, ta, tb, to, a, b)
            assert factory(ta, tb, to, rnd, "wrap")(a, b) == fixpt.wrap(x, to), (kind, ta, tb, to, a, b)
        for kind, f1 in (("convert", lambda o: fixpt.converter(ta, to, rnd, o)),
                         ("neg", lambda o: fixpt.negator(ta, to, rnd, o)),
                         ("abs", lambda o: fixpt.absolute(ta, to, rnd, o)),
                         ("shift", lambda o: fixpt.shifter(ta, 3, to, rnd, o))):
            x = pre_overflow(kind, (ta,), to, rnd, 3)(a)
            assert f1("saturate")(a) == fixpt.saturate(x, to) and f1("wrap")(a) == fixpt.wrap(x, to), (kind, ta, to, a)
        # from double: a real value into a fixed-point type
        r = rng.uniform(-300, 300)
        dbl = parse_type("double")
        x = pre_overflow("convert", (dbl,), to, rnd)(r)
        assert fixpt.converter(dbl, to, rnd, "saturate")(r) == fixpt.saturate(x, to)


# ===================================================================== lookup tables
def test_lookup_output_saturation_is_counted():
    # y = 20 u / 2 for u in [0, 2] (table 0 .. 20 in sfix16_En8), into sfix8_En4 (max 127/16 =
    # 7.9375): floor rounding (the block's default), so a tick saturates when floor(10 u * 16) > 127
    from mbd.blocks import Lookup1D
    d = Diagram("m")
    c = d.add(Component("c", PERIOD), "c")
    lut = c.add(Lookup1D([0.0, 2.0], [0.0, 20.0], table_type="sfix16_En8", dtype="sfix8_En4"), "lut")
    c.connect(c.inport("u", "sfix16_En8"), lut)
    c.connect(lut, c.outport("y", "sfix8_En4"))
    d.connect(d.add(Ramp(slope=1.0), "r"), c.inp.u, name="u")
    d.name_signal(c.out.y, "y")
    d.log("u", "y")
    res = simulate(d, T_END, mode="fixed", dt=PERIOD, diagnostics="record")
    # the inport rounds u to nearest in sfix16_En8; the table interpolates that exactly
    us = [Fraction(nearest(Fraction(float(x)) * 256), 256) for x in res["u"]]
    exact_y = [10 * min(max(u, Fraction(0)), Fraction(2)) for u in us]
    over = [y for y in exact_y if math.floor(y * 16) > 127]
    (s,) = by_kind(res, DiagnosticKind.SATURATION)
    assert s.block_path == "m/c/lut" and s.op == "lookup1d" and s.count == len(over)
    assert s.worst == float(Fraction(math.floor(max(over) * 16), 16)) == 20.0


def test_lookup_that_fits_is_not_instrumented():
    from mbd.blocks import Lookup1D
    d = Diagram("m")
    c = d.add(Component("c", PERIOD), "c")
    lut = c.add(Lookup1D([0.0, 2.0], [0.0, 7.0], table_type="sfix16_En8", dtype="sfix8_En4"), "lut")
    c.connect(c.inport("u", "sfix16_En8"), lut)
    c.connect(lut, c.outport("y", "sfix8_En4"))
    d.connect(d.add(Ramp(slope=1.0), "r"), c.inp.u, name="u")
    sim = Simulator(d, "fixed", dt=PERIOD, diagnostics="record")
    assert not [p for p in sim.monitor.probes if p.path == "m/c/lut"]


@pytest.mark.parametrize("rnd", ["floor", "nearest"])
def test_lookup_pre_overflow_then_saturate_is_fixpt(rnd):
    from mbd.builder import Builder
    from mbd.diagnostics import lookup_pre_overflow
    rng = random.Random(5)
    for _ in range(60):
        tx, tb, tt, to = (parse_type(rng.choice(TYPES[:3])) for _ in range(4))
        n = rng.randint(2, 5)
        bp = sorted(rng.sample(range(tb.min_stored, tb.max_stored + 1), n))
        table = [rng.randint(tt.min_stored, tt.max_stored) for _ in range(n)]
        b = Builder()
        b.origin = "lut"
        x = b.emit_input("x", tx)
        b.lookup1d(x, [fixpt.real(v, tb) for v in bp], [fixpt.real(v, tt) for v in table], tb, tt, to, rnd)
        op = b.ops[-1]
        assert list(op.attrs["bp"]) == bp and list(op.attrs["table"]) == table
        pre = lookup_pre_overflow(op)
        f = fixpt.interpolator1d(tx, bp, tb, table, tt, to, rnd)
        for _ in range(50):
            a = rng.randint(tx.min_stored, tx.max_stored)
            assert f(a) == fixpt.saturate(pre(a), to), (tx, tb, tt, to, bp, table, a)


def test_lookup2d_pre_overflow_then_saturate_is_fixpt():
    from mbd.builder import Builder
    from mbd.diagnostics import lookup_pre_overflow
    rng = random.Random(7)
    for _ in range(40):
        tx, ty, tb, tt, to = (parse_type(rng.choice(TYPES[:3])) for _ in range(5))
        nx, ny = rng.randint(2, 4), rng.randint(2, 4)
        bpx = sorted(rng.sample(range(tb.min_stored, tb.max_stored + 1), nx))
        bpy = sorted(rng.sample(range(tb.min_stored, tb.max_stored + 1), ny))
        table = [[rng.randint(tt.min_stored, tt.max_stored) for _ in range(ny)] for _ in range(nx)]
        b = Builder()
        b.origin = "lut2"
        x, y = b.emit_input("x", tx), b.emit_input("y", ty)
        b.lookup2d(x, y, [fixpt.real(v, tb) for v in bpx], [fixpt.real(v, tb) for v in bpy],
                   [[fixpt.real(v, tt) for v in row] for row in table], tb, tb, tt, to, "nearest")
        op = b.ops[-1]
        pre = lookup_pre_overflow(op)
        f = fixpt.interpolator2d(tx, ty, op.attrs["bpx"], tb, op.attrs["bpy"], tb, op.attrs["table"], tt, to, "nearest")
        for _ in range(30):
            a, c = rng.randint(tx.min_stored, tx.max_stored), rng.randint(ty.min_stored, ty.max_stored)
            assert f(a, c) == fixpt.saturate(pre(a, c), to)


def test_first_time_is_the_tick_time_when_no_block_reads_the_time():
    # nothing here reads t (the loop leaves its time out when nothing does): an accumulator of a
    # constant 1 in sfix16_En8, y[k] = 1 + y[k-1], y[-1] = 0, so the exact sum is k + 1 and first
    # exceeds the type's maximum 32767 / 256 at the first k with k + 1 > 32767 / 256
    from mbd.blocks import UnitDelay

    def build() -> Diagram:
        d = Diagram("m")
        c = d.add(Component("c", PERIOD), "c")
        s = c.add(Sum("++", dtype="sfix16_En8"), "acc")
        z = c.add(UnitDelay(0.0, dtype="sfix16_En8"), "z")
        c.connect(c.inport("x", "sfix16_En8"), s.inp.u1)
        c.connect(z, s.inp.u2)
        c.connect(s, z)
        c.connect(s, c.outport("y", "sfix16_En8"))
        d.connect(d.add(Constant(1.0), "one"), c.inp.x)
        d.name_signal(c.out.y, "y")
        d.log("y")
        return d

    k_first = next(k for k in range(10_000) if Fraction(k + 1) > Fraction(32767, 256))
    (d,) = by_kind(simulate(build(), 3.0, mode="fixed", dt=PERIOD, diagnostics="record"), DiagnosticKind.SATURATION)
    assert d.block_path == "m/c/acc" and d.first_time == pytest.approx(k_first * PERIOD)
    assert d.count == 301 - k_first                     # every tick from k_first to 3 s
    with pytest.raises(FixedPointDiagnosticError) as e:
        simulate(build(), 3.0, mode="fixed", dt=PERIOD, diagnostics="error")
    assert e.value.diagnostic.first_time == pytest.approx(k_first * PERIOD)
