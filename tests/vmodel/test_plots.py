"""The evidence plots: what each assessment says its plot shows (the spec), checked against numpy
on the same trace, and the SVG it is drawn as (parses, is 960 px wide, names what it marks)."""
from __future__ import annotations

import math
import types
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np
import pytest

from mbd.scenario import Loop
from vmodel.assessments.margin import Margin
from vmodel.assessments.step import Step
from vmodel.assessments.trigger_response import TriggerResponse
from vmodel.assessments.window import Always, Eventually
from vmodel.expr import parse_expression
from vmodel.plots import LoopPlot, TracePlot, nice_ticks, render_svg, svg_texts
from vmodel.vocabulary import FAIL, PASS, Mode

SVG = "{http://www.w3.org/2000/svg}"
T = np.round(np.arange(0.0, 20.0 + 1e-9, 0.01), 10)
#: a speed that sags after a grade at 5 s and recovers: |v - v_ref| peaks at 0.8 near t = 7.5 s
V_REF = np.full_like(T, 20.0)
V = 20.0 - 0.8 * np.exp(-((T - 7.5) / 1.2) ** 2) + 0.05 * np.sin(3.0 * T)


def _ctx(signals: dict[str, np.ndarray], t: np.ndarray = T, model: object = None) -> SimpleNamespace:
    run = SimpleNamespace(time=t, signals=signals, units={n: "m/s" for n in signals}, names=list(signals))
    return SimpleNamespace(runs=lambda scenario: {Mode.MIL_FLOAT: run}, plots=True, model=model,
                           no_sil_reason=lambda scenario: None)


def _one(assessment, ctx) -> tuple:
    (ev,) = assessment.evaluate("R-1", ctx)
    return ev, ev.plot


def _svg(spec) -> ET.Element:
    return ET.fromstring(render_svg(spec, "test"))


@pytest.mark.parametrize("bound", [1.0, 0.7])
def test_an_always_plot_draws_the_quantity_against_its_bound_and_marks_the_tightest_point(bound):
    window = (2.0, 18.0)
    check = Always(scenario="s", modes=(Mode.MIL_FLOAT,), expr=parse_expression(f"abs(v - v_ref) < {bound}"),
                   window=window)
    ev, plot = _one(check, _ctx({"v": V, "v_ref": V_REF}))
    assert isinstance(plot, TracePlot)
    # computed here from the trace, not by the code under test
    quantity = np.abs(V - V_REF)
    inside = (T >= window[0]) & (T <= window[1])
    k = np.flatnonzero(inside)[np.argmin((bound - quantity)[inside])]
    (series,) = plot.series
    assert series.label == "abs(v - v_ref)" and np.array_equal(series.y, quantity)
    assert [b.value for b in plot.bounds] == [bound]
    assert plot.marker is not None and plot.marker.t == T[k] and plot.marker.y == pytest.approx(quantity[k])
    assert plot.margin is not None and np.allclose(plot.margin.y, bound - quantity)
    assert np.argmin(np.where(inside, plot.margin.y, np.inf)) == k
    assert ev.margin == pytest.approx(bound - quantity[k])
    assert any(s.kind == "window" and (s.t0, s.t1) == window for s in plot.spans)
    violated = [s for s in plot.spans if s.kind == "violation"]
    if bound == 1.0:
        assert ev.verdict == PASS and plot.marker.kind == "tightest" and not violated
    else:
        # the samples where the bound is broken: one interval, from numpy
        bad = np.flatnonzero(inside & (quantity >= bound))
        assert ev.verdict == FAIL and plot.marker.kind == "violation"
        assert [(s.t0, s.t1) for s in violated] == [(T[bad[0]], T[bad[-1]])]
    texts = svg_texts(render_svg(plot))
    assert f"bound: abs(v - v_ref) < {bound:g}" in texts
    assert any(t.startswith(("tightest: t = ", "worst violation: t = ")) for t in texts)
    assert "margin [m/s]" in texts                      # the secondary axis


def test_a_range_plot_draws_both_bounds():
    u = np.clip(0.5 + 0.7 * np.sin(T), 0.0, 1.0)
    check = Always(scenario="s", modes=(Mode.MIL_FLOAT,), expr=parse_expression("0 <= u <= 1"))
    _, plot = _one(check, _ctx({"u": u}))
    assert plot.series[0].label == "u" and sorted(b.value for b in plot.bounds) == [0.0, 1.0]
    # the least robust sample: the one closest to either bound (numpy's first, as the assessment's)
    assert plot.marker.t == T[np.argmin(np.minimum(u - 0.0, 1.0 - u))]


def test_an_eventually_plot_marks_the_best_point():
    check = Eventually(scenario="s", modes=(Mode.MIL_FLOAT,), expr=parse_expression("v < 19.5"))
    ev, plot = _one(check, _ctx({"v": V, "v_ref": V_REF}))
    assert ev.verdict == PASS and plot.marker.kind == "best" and plot.marker.t == T[np.argmax(19.5 - V)]


def test_a_condition_of_no_single_quantity_plots_its_robustness_against_zero():
    check = Always(scenario="s", modes=(Mode.MIL_FLOAT,), expr=parse_expression("v > 19 and v_ref > 19"))
    _, plot = _one(check, _ctx({"v": V, "v_ref": V_REF}))
    assert plot.series[0].label.startswith("robustness of") and [b.value for b in plot.bounds] == [0.0]
    assert plot.margin is None        # the plotted series is the margin already
    assert np.allclose(plot.series[0].y, np.minimum(V - 19, V_REF - 19))


def test_a_trigger_response_plot_shades_the_deadline_of_the_worst_trigger():
    grade = np.where(T >= 5.0, 4.0, 0.0)
    check = TriggerResponse(scenario="s", modes=(Mode.MIL_FLOAT,), trigger=parse_expression("grade > 0.1"),
                            response=parse_expression("abs(v - v_ref) < 0.3"), within=8.0, hold=2.0)
    ev, plot = _one(check, _ctx({"v": V, "v_ref": V_REF, "grade": grade}))
    (due,) = [s for s in plot.spans if s.kind == "deadline"]
    assert (due.t0, due.t1) == (5.0, 13.0)            # the trigger at 5 s, within 8 s
    assert plot.marker.t == 5.0 and plot.margin is None
    # answered when |v - v_ref| < 0.3 again for 2 s after the sag: from numpy
    ok = np.abs(V - V_REF) < 0.3
    after = np.flatnonzero((T > 7.5) & ok)[0]
    (held,) = [s for s in plot.spans if s.kind == "hold"]
    assert held.t0 == pytest.approx(T[after]) and held.t1 == pytest.approx(T[after] + 2.0)


def test_a_settling_plot_draws_its_deadline_band_and_close_up():
    tau = 2.0
    y = np.where(T < 5.0, 20.0, 25.0 - 5.0 * np.exp(-(T - 5.0) / tau))
    ref = np.where(T < 5.0, 20.0, 25.0)
    check = Step(scenario="s", modes=(Mode.MIL_FLOAT,), signal="v", reference="v_ref", at=5.0,
                 metric="settling_time", maximum=10.0, band=0.02)
    ev, plot = _one(check, _ctx({"v": y, "v_ref": ref}))
    assert ev.verdict == PASS
    # a first-order lag settles into 2 % after tau * ln(50)
    settle = 5.0 + tau * math.log(50.0)
    assert plot.marker is not None and plot.marker.t == pytest.approx(settle, abs=0.011)
    assert plot.band is not None and plot.band[:2] == pytest.approx((25.0 - 0.1, 25.0 + 0.1))
    assert [d.t for d in plot.deadlines if "settling" in d.label] == [15.0]
    assert plot.zoom is not None and plot.zoom[2] < 24.9 and plot.zoom[3] > 25.1
    texts = svg_texts(render_svg(plot))
    assert "settling time at most 10 s (t = 15 s)" in texts and "close-up" in texts


def test_an_overshoot_plot_draws_the_limit_at_its_percentage_of_the_step():
    y = np.where(T < 5.0, 20.0, 25.0 - 5.0 * np.exp(-(T - 5.0)) * np.cos(2.0 * (T - 5.0)))
    check = Step(scenario="s", modes=(Mode.MIL_FLOAT,), signal="v", at=5.0, metric="overshoot", maximum=2.0)
    ev, plot = _one(check, _ctx({"v": y}))
    final = y[-1]
    assert [b.value for b in plot.bounds] == pytest.approx([final + 0.02 * (final - 20.0)])
    assert plot.marker.t == T[np.argmax(y)]
    assert ev.verdict == (PASS if y.max() <= plot.bounds[0].value else FAIL)


def _loop_module(k: float) -> types.ModuleType:
    import control

    module = types.ModuleType("scratch_loop_model")
    module.LOOPS = {"l": Loop("l", "k / (s (s + 1) (s + 2))", lambda op: control.tf([k], [1.0, 3.0, 2.0, 0.0]))}
    return module


def test_a_margin_check_gets_bode_and_nyquist_with_its_margins_marked():
    """L(s) = k / (s (s + 1) (s + 2)): the phase crosses -180 deg at sqrt(2) rad/s, where |L| = k/6,
    so the gain margin is 20 log10(6 / k) dB."""
    k = 2.0
    check = Margin(scenario="s", loop="l", at=0.0, metric="gain_margin", minimum=6.0)
    (ev,) = check.evaluate("R-1", _ctx({"v": V}, model=_loop_module(k)))
    plot = ev.plot
    assert isinstance(plot, LoopPlot)
    assert plot.phase_crossover == pytest.approx(math.sqrt(2.0), rel=1e-6)
    assert plot.gain_margin_db == pytest.approx(20 * math.log10(6.0 / k), rel=1e-6)
    w = plot.omega
    assert np.allclose(plot.response, k / (1j * w * (1j * w + 1) * (1j * w + 2)))
    assert w[0] < plot.gain_crossover / 10 and w[-1] > plot.phase_crossover * 10
    texts = svg_texts(render_svg(plot))
    assert f"GM {20 * math.log10(6.0 / k):.4g} dB" in texts and "Nyquist" in texts and "Bode" in texts
    assert any(t.startswith("PM ") for t in texts) and "-1" in texts
    assert "required gain margin: 6 dB (the line at |L| = -GM)" in texts


def test_plots_are_off_when_asked():
    check = Always(scenario="s", modes=(Mode.MIL_FLOAT,), expr=parse_expression("v < 30"))
    ctx = _ctx({"v": V})
    ctx.plots = False
    (ev,) = check.evaluate("R-1", ctx)
    assert ev.plot is None


def test_user_text_in_a_plot_is_escaped():
    check = Always(scenario="s<script>", modes=(Mode.MIL_FLOAT,), expr=parse_expression("v < 30"))
    _, plot = _one(check, _ctx({"v": V}))
    svg = render_svg(plot, 'x"><script>')
    assert "<script>" not in svg and ET.fromstring(svg) is not None


@pytest.mark.parametrize("lo, hi", [(0.0, 1.0), (-3.3, 47.0), (19.2, 20.01), (1e-6, 3e-6), (-250.0, 10.0)])
def test_ticks_are_round_and_cover_the_range(lo, hi):
    ticks = nice_ticks(lo, hi)
    assert 3 <= len(ticks) <= 12 and all(lo - 1e-12 <= x <= hi + 1e-12 for x in ticks)
    step = ticks[1] - ticks[0]
    mantissa = step / 10 ** math.floor(math.log10(step))
    assert min(abs(mantissa - m) for m in (1, 2, 2.5, 5, 10)) < 1e-6
    assert ticks[0] - lo < step + 1e-12 and hi - ticks[-1] < step + 1e-12
