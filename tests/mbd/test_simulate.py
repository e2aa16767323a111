"""The simulator's per-tick procedure (docs/simulation.md) against independent formulas."""
import csv

import numpy as np
import pytest

from mbd.blocks import Constant, Gain, Integrator, Step, Sum, UnitDelay
from mbd.diagram import Component, Diagram
from mbd.errors import SimulationError
from mbd.simulate import Simulator, simulate


def _decay(name="decay"):
    """dx/dt = -x, x(0) = 1."""
    d = Diagram(name)
    integ = d.add(Integrator(1.0), "x")
    g = d.add(Gain(-1.0), "g")
    d.connect(integ, g)
    d.connect(g, integ)
    d.log(integ.out.y, name="x", unit="m")
    return d


def test_rk4_matches_the_closed_form_rk4_recurrence():
    # Classical RK4 on dx/dt = -x multiplies x by 1 - h + h^2/2 - h^3/6 + h^4/24 per step.
    h = 0.05
    r = simulate(_decay(), 2.0, dt=h)
    amp = 1 - h + h**2 / 2 - h**3 / 6 + h**4 / 24
    expected = amp ** np.arange(len(r.time))
    np.testing.assert_allclose(r["x"], expected, rtol=1e-13, atol=0)
    assert r.time[-1] == 2.0 and len(r.time) == 41


def test_scipy_solver_matches_the_exact_solution():
    r = simulate(_decay(), 1.0, solver="scipy", dt=None, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(r["x"], np.exp(-r.time), rtol=1e-8)


def test_time_is_an_integer_tick_count_and_sample_hits_are_exact():
    # A counter at period 0.03 s, offset 0.01 s, next to a 0.01 s rate: the base tick is 0.01 s and
    # the counter increments exactly at ticks 1, 4, 7, ... (k >= 1 and (k - 1) % 3 == 0).
    d = Diagram("hits")
    one = d.add(Constant(1.0, dtype="int16"), "one")
    s = d.add(Sum("++", sample_time=(0.03, 0.01)), "s")
    z = d.add(UnitDelay(0.0, dtype="int16", sample_time=(0.03, 0.01)), "z")
    d.connect(one, s.inp.u1)
    d.connect(z, s.inp.u2)
    d.connect(s, z)
    fast = d.add(UnitDelay(0.0, sample_time=0.01), "fast")
    d.connect(d.add(Constant(0.0), "zero"), fast)
    d.log(s.out.y, name="count")
    d.log(fast.out.y, name="fast")
    r = simulate(d, 3.0)
    k = np.arange(len(r.time))
    hits = (k >= 1) & ((k - 1) % 3 == 0)
    expected = np.cumsum(hits)                      # outputs hold between hits; 0 before the first
    np.testing.assert_array_equal(r["count"], expected)
    np.testing.assert_array_equal(r.time, k / 100)   # no accumulated float error


def test_step_source_switches_exactly_at_its_tick():
    d = Diagram("stp")
    st = d.add(Step(time=0.3, initial=1.0, final=5.0), "st")
    z = d.add(UnitDelay(sample_time=0.1), "z")
    d.connect(st, z)
    d.log(st.out.y, name="step")
    r = simulate(d, 0.6)
    np.testing.assert_array_equal(r["step"], [1, 1, 1, 5, 5, 5, 5])


def _accumulator(period=0.1):
    m = Diagram("acc_model")
    c = m.add(Component("acc", period))
    ui, yo = c.inport("u", "sfix16_En8"), c.outport("y", "sfix16_En8")
    z = c.add(UnitDelay(0.0, "sfix16_En8"), "z")
    s = c.add(Sum("++", dtype="sfix16_En8"), "s")
    c.connect(ui, s.inp.u1)
    c.connect(z, s.inp.u2)
    c.connect(s, z)
    c.connect(z, yo)
    m.connect(m.add(Constant(0.3), "c"), c.inp.u)
    m.log(c.out.y, name="y")
    return m


def test_float_mode_overrides_fixed_types_to_double_and_fixed_mode_is_bit_true():
    rf = simulate(_accumulator(), 1.0, mode="float")
    rx = simulate(_accumulator(), 1.0, mode="fixed")
    k = np.arange(11)
    np.testing.assert_allclose(rf["y"], 0.3 * k, rtol=1e-15)
    # The inport rounds 0.3 to nearest in sfix16_En8: round(0.3 * 256) = 77 -> 77/256 per step.
    np.testing.assert_array_equal(rx.stored["y"], 77 * k)
    assert rx.types["y"].name == "sfix16_En8" and rf.types["y"].name == "double"


def test_fixed_mode_saturates_at_the_type_limit():
    m = _accumulator()
    m.children["c"].value = 100.0                 # 25600 stored per step: saturates at 32767
    r = simulate(m, 0.5, mode="fixed")
    assert r.stored["y"].max() == 32767
    np.testing.assert_array_equal(r.stored["y"][:3], [0, 25600, 32767])


def test_discrete_states_update_after_all_outputs():
    # Two delays in a chain: y2 lags y1 by one sample, which requires y2's update to read y1's
    # *output*, not y1's new state.
    d = Diagram("chain")
    st = d.add(Step(time=0.0, initial=0.0, final=1.0, sample_time=0.1), "st")
    z1 = d.add(UnitDelay(sample_time=0.1), "z1")
    z2 = d.add(UnitDelay(sample_time=0.1), "z2")
    d.connect(st, z1)
    d.connect(z1, z2)
    d.log(z1.out.y, name="y1")
    d.log(z2.out.y, name="y2")
    r = simulate(d, 0.3)
    np.testing.assert_array_equal(r["y1"], [0, 1, 1, 1])
    np.testing.assert_array_equal(r["y2"], [0, 0, 1, 1])


def test_continuous_plant_sees_the_held_discrete_output():
    # A discrete controller at 0.1 s outputs the step it samples; the integrator of that held
    # signal is a ramp that changes slope only at hits: x(t) = 0 until the first hit after 0.25 s.
    d = Diagram("held")
    st = d.add(Step(time=0.25, initial=0.0, final=2.0), "st")
    c = d.add(Component("ctrl", 0.1))
    i, o = c.inport("u", "double"), c.outport("y", "double")
    g = c.add(Gain(1.0), "g")
    c.connect(i, g, o)
    integ = d.add(Integrator(0.0), "integ")
    d.connect(st, c.inp.u)
    d.connect(c.out.y, integ)
    d.log(integ.out.y, name="x")
    r = simulate(d, 0.6, dt=0.01)
    expected = np.where(r.time > 0.3, 2.0 * (r.time - 0.3), 0.0)
    np.testing.assert_allclose(r["x"], expected, atol=1e-12)


def test_exports_csv_npz_and_png(tmp_path):
    r = simulate(_decay(), 0.2, dt=0.1)
    p = r.to_csv(tmp_path / "out.csv")
    rows = list(csv.reader(open(p)))
    assert rows[0] == ["time", "x"]
    assert [float(v) for v in rows[2]] == [0.1, r["x"][1]]
    z = np.load(r.to_npz(tmp_path / "out.npz"))
    np.testing.assert_array_equal(z["signal/x"], r["x"])
    r.plot(tmp_path / "out.png")
    assert (tmp_path / "out.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]  # no temporary left


def test_t_end_must_be_a_whole_number_of_ticks():
    with pytest.raises(SimulationError, match="base ticks"):
        Simulator(_decay(), dt=0.1).run(0.25)


def test_generated_code_is_straight_line_not_a_block_interpreter():
    sim = Simulator(_accumulator(), mode="fixed")
    src = sim.source
    assert "def run(n_ticks):" in src and "for k in range(n_ticks + 1):" in src
    assert ".output(" not in src and "Block" not in src
    assert src.count("def ") == 1


def test_scipy_solver_with_a_derivative_that_is_a_constant_or_a_held_signal():
    # dx/dt = 1 (a constant) and dz/dt = the 0.1 s sample of a ramp: both are operands that the
    # derivative function must receive from outside its own computations
    from mbd.blocks import Ramp, ZeroOrderHold
    d = Diagram("held_derivatives")
    x = d.add(Integrator(0.0), "x")
    d.connect(d.add(Constant(1.0), "one"), x)
    z = d.add(Integrator(0.0), "z")
    zoh = d.add(ZeroOrderHold(sample_time=0.1), "zoh")
    d.connect(d.add(Ramp(slope=1.0), "ramp"), zoh)
    d.connect(zoh, z)
    d.log(x.out.y, name="x")
    d.log(z.out.y, name="z")
    r = simulate(d, 1.0, solver="scipy", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r["x"], r.time, atol=1e-12)
    # z integrates the staircase 0.1*floor(t/0.1): at t = 0.1 j, z = 0.01 * j (j - 1) / 2
    j = np.arange(11)
    np.testing.assert_allclose(r["z"], 0.01 * j * (j - 1) / 2, atol=1e-12)


def test_scipy_output_step_follows_dt():
    r = simulate(_decay(), 1.0, solver="scipy", dt=0.01)
    assert len(r.time) == 101


def _identity_component_model(convert_to: str):
    """An integrator of 1.0 sampled by a 0.1 s component whose only block passes its input on."""
    from mbd.blocks import DataTypeConversion
    d = Diagram("hold")
    integ = d.add(Integrator(0.0), "integ")
    d.connect(d.add(Constant(1.0), "one"), integ)
    c = d.add(Component("ctl", 0.1))
    i, o = c.inport("u", "double"), c.outport("y", convert_to)
    dtc = c.add(DataTypeConversion(convert_to), "dtc")
    c.connect(i, dtc, o)
    d.connect(integ, c.inp.u)
    d.log(c.out.y, name="y")
    return d


@pytest.mark.parametrize("convert_to", ["double", "sfix16_En8"])
def test_a_discrete_output_holds_between_hits_even_through_an_identity(convert_to):
    # The component samples t at 0, 0.1, 0.2, ... and holds: at t = 0.05 j the output is
    # 0.1 * floor(j / 2) in both modes (in fixed point, floored to 1/256): not t itself.
    for mode in ("float", "fixed"):
        r = simulate(_identity_component_model(convert_to), 0.3, mode=mode, dt=0.05)
        expected = 0.1 * (np.arange(7) // 2)
        if mode == "fixed" and convert_to != "double":
            expected = np.floor(expected * 256) / 256     # DataTypeConversion rounds with floor
        np.testing.assert_allclose(r["y"], expected, atol=1e-12)


def test_float_mode_keeps_builtin_integers():
    # A uint8 counter that wraps: 100 per step modulo 256, in both modes (integers are not overridden)
    d = Diagram("counter")
    c = d.add(Component("cnt", 0.1))
    o = c.outport("n", "uint8")
    z = c.add(UnitDelay(0.0, dtype="uint8"), "z")
    s = c.add(Sum("++", dtype="uint8", ovf="wrap"), "s")
    c.connect(c.add(Constant(100, dtype="uint8"), "inc"), s.inp.u1)
    c.connect(z, s.inp.u2)
    c.connect(s, z)
    c.connect(s, o)
    d.log(c.out.n, name="n")
    for mode in ("float", "fixed"):
        r = simulate(d, 0.4, mode=mode)
        np.testing.assert_array_equal(r["n"], [(100 * (k + 1)) % 256 for k in range(5)])
        assert r.types["n"].name == "uint8"


def test_a_run_whose_log_would_not_fit_is_refused_before_it_starts():
    """simulate(model, 1e12) used to run into a MemoryError; now the estimate is checked first."""
    with pytest.raises(SimulationError) as info:
        simulate(_decay(), 1e12, dt=0.5)
    message = str(info.value)
    # 2e12 ticks and tick 0, one signal and time, 8 bytes each: 32 TB = 29.1 TiB
    assert ("decay: t_end=1000000000000.0 s (2,000,000,000,000 ticks of 0.5 s) would log 2,000,000,000,001 "
            "samples x 2 columns (1 signal and time) x 8 bytes = 29.1 TiB, more than the limit of") in message
    assert "mbd.simulate.max_log_bytes" in message


def test_the_log_limit_is_2_gib_or_an_eighth_of_physical_memory():
    import os

    import mbd.simulate as S

    physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert S.max_log_bytes() == min(2 * 2**30, physical // 8)
    limit = S.max_log_bytes()
    columns = 3
    fits = limit // (columns * 8) - 1              # ticks after tick 0 that just fit
    S.check_log_size(fits, columns - 1)            # no error at the limit
    with pytest.raises(SimulationError, match="more than the limit"):
        S.check_log_size(fits + 1, columns - 1)


def test_plot_of_infinite_and_nan_signals_marks_them_and_writes_the_png(tmp_path):
    """An infinite sample used to crash matplotlib's autoscaling (and so does a finite range
    whose width overflows, 1e308 next to -1e308)."""
    from mbd.simulate import SimResult
    from mbd.types import DOUBLE

    t = np.arange(6) * 0.5
    signals = {"a": np.array([0.0, 1.0, np.inf, np.inf, 2.0, 3.0]),
               "b": np.array([0.0, np.nan, 1.0, -np.inf, 0.0, 0.0]),
               "c": np.array([0.0, 1e308, -1e308, 0.0, 0.0, 0.0]),
               "e": np.full(6, np.inf)}
    r = SimResult(t, signals, dict(signals), {n: "m" for n in signals}, {n: DOUBLE for n in signals}, "float")
    r.plot(tmp_path / "p.png")
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"
    # only non-finite samples count (1e308 is a number); the first one, and its kind
    assert r.non_finite() == {"a": (1.0, "inf"), "b": (0.5, "NaN"), "e": (0.0, "inf")}


def test_draw_trace_leaves_gaps_and_labels_the_edge_markers():
    from matplotlib.figure import Figure

    from mbd.plotting import draw_trace

    ax = Figure().subplots()
    first = draw_trace(ax, np.arange(5.0), np.array([0.0, np.inf, 1.0, np.nan, -np.inf]), label="y")
    assert first == {"+inf": 1.0, "-inf": 4.0, "NaN": 3.0}
    line = ax.get_lines()[0]
    assert np.isnan(line.get_ydata()[[1, 3, 4]]).all() and list(line.get_ydata()[[0, 2]]) == [0.0, 1.0]
    labels = [ln.get_label() for ln in ax.get_lines()[1:]]
    assert labels == ["y: +inf or > 1e+300 (not drawn; from t = 1 s)", "y: -inf or < -1e+300 (not drawn; from t = 4 s)",
                      "y: NaN (not drawn; from t = 3 s)"]
    assert ax.get_ylim()[0] < 0.0 and ax.get_ylim()[1] > 1.0 and np.isfinite(ax.get_ylim()).all()


@pytest.mark.parametrize("mask", [0o022, 0o027])
def test_written_files_get_the_ordinary_permissions(tmp_path, mask):
    """to_csv, to_npz and plot wrote through mkstemp and left their files 0600: a colleague, a web
    server or a CI artifact upload could not read them. They get what open() would give."""
    import os
    import stat

    res = simulate(_decay(), 0.5, dt=0.1)
    old = os.umask(mask)
    try:
        (tmp_path / "reference").write_text("")        # what an ordinary open() makes under this umask
        written = [res.to_csv(tmp_path / "out" / "r.csv"), res.to_npz(tmp_path / "out" / "r.npz")]
        res.plot(tmp_path / "out" / "r.png")            # (returns the figure, not the path)
        written.append(tmp_path / "out" / "r.png")
    finally:
        os.umask(old)
    expected = stat.S_IMODE((tmp_path / "reference").stat().st_mode)
    assert expected == 0o666 & ~mask
    assert {p.name: stat.S_IMODE(p.stat().st_mode) for p in written} == {p.name: expected for p in written}
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["r.csv", "r.npz", "r.png"]


def _reference_csv(header, columns) -> bytes:
    """The CSV as the csv module writes it, one row at a time, each value as repr(float(x))."""
    import io
    f = io.StringIO(newline="")
    w = csv.writer(f)
    w.writerow(header)
    for row in zip(*columns):
        w.writerow([repr(float(x)) for x in row])
    return f.getvalue().encode()


def _awkward_result(n: int):
    """A result whose columns hold every kind of double in runs and alone: signed zeros next to
    each other, NaN (two payloads), infinities, subnormals, the extremes, values whose repr
    switches to an exponent, a constant, and integer and boolean signals."""
    from mbd.simulate import SimResult
    from mbd.types import BOOLEAN, DOUBLE, parse_type
    rng = np.random.default_rng(11)
    nan2 = np.frombuffer(np.array([0x7FF8000000000001], dtype=np.int64).tobytes(), dtype=np.float64)[0]
    special = np.array([0.0, -0.0, np.nan, nan2, np.inf, -np.inf, 5e-324, -2.2250738585072014e-308,
                        1.7976931348623157e308, 1e16, 9999999999999998.0, 1e-5, 0.0001, 0.1, 1 / 3])
    runs = np.repeat(rng.choice(special, size=n // 7 + 1), 7)[:n]
    mixed = rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n)
    mixed[rng.integers(0, n, n // 10)] = special[rng.integers(0, special.size, n // 10)]
    signals = {"runs": runs, "mixed": mixed, "zeros": np.where(np.arange(n) % 2 == 0, 0.0, -0.0),
               "const": np.full(n, 20.0), "count": np.arange(n, dtype=np.int64) * 3 - n,
               'odd, "name"': (np.arange(n) % 5 == 0)}
    types = {k: DOUBLE for k in signals}
    types["count"], types['odd, "name"'] = parse_type("int32"), BOOLEAN
    return SimResult(np.arange(n) / 1000.0, signals, dict(signals), {k: None for k in signals}, types, "float")


@pytest.mark.parametrize("n", [0, 1, 2, 997])
def test_csv_is_byte_for_byte_the_csv_module_with_repr(tmp_path, monkeypatch, n):
    """to_csv's text against the csv module's writer built here, at a chunk size that cuts runs
    of equal values; and every value reads back as the same double (bits compared)."""
    import mbd.simulate as simulate_module
    monkeypatch.setattr(simulate_module, "CSV_CHUNK_ROWS", 64)
    r = _awkward_result(n)
    path = r.to_csv(tmp_path / "r.csv")
    assert path.read_bytes() == _reference_csv(["time"] + r.names, [r.time] + list(r.signals.values()))
    rows = list(csv.reader(open(path, newline="")))
    assert rows[0] == ["time"] + r.names and len(rows) == n + 1
    for j, name in enumerate(["time"] + r.names):
        want = np.asarray(r.time if name == "time" else r.signals[name], dtype=np.float64)
        got = np.array([float(row[j]) for row in rows[1:]], dtype=np.float64)
        nan = np.isnan(want)
        assert np.array_equal(np.isnan(got), nan)
        assert np.array_equal(got[~nan].view(np.int64), want[~nan].view(np.int64)), name   # -0.0 too


def test_csv_of_a_simulation_is_byte_for_byte_the_csv_module_with_repr(tmp_path):
    r = simulate(_accumulator(), 2.0, mode="fixed")
    ref = _reference_csv(["time"] + r.names, [r.time] + list(r.signals.values()))
    assert r.to_csv(tmp_path / "acc.csv").read_bytes() == ref
