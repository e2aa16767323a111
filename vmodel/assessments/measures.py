"""The measures of the assessments: vectorized checks of a trace (or a loop) with a robustness margin.

They know nothing of requirement files; the kinds of :mod:`vmodel.assessments` call them.

Each assessment returns an :class:`Outcome`: whether it passed, and its *margin* -- how far from
violation it is, in the unit of the quantity checked (positive: satisfied with that much room;
negative: violated by that much). The exact definitions are in ``docs/assessments.md``:

* :func:`assess_always`, :func:`assess_eventually`: a predicate (:mod:`vmodel.expr`) over a window;
* :func:`assess_trigger_response`: whenever a trigger becomes true, a response must become true
  within ``within`` seconds and stay true for ``hold`` seconds (Simulink Test's trigger-response);
* :func:`step_metrics`, :func:`assess_step`: rise, settling, overshoot, ... as ``control.step_info``
  defines them, for a step at any time, from any initial value, up or down;
* :func:`loop_margins`, :func:`assess_margin`: gain and phase margins and closed-loop bandwidth;
* :func:`assess_bound`: a measured number against limits (code size, equivalence error, ...).

Everything is numpy/scipy over whole arrays; the only Python loop is over trigger events.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from mbd.errors import AssessmentError
from vmodel.expr import Expr, always, eventually, sample_period, window_samples

if TYPE_CHECKING:
    import control

# python-control (and the scipy it loads) is imported by the functions that compute with it, not
# with this module: it takes seconds to import, and the assessment registry (which requirement
# loading and ``mbd --help`` need) imports this module for its metric tables only.

__all__ = ["Outcome", "assess_always", "assess_eventually", "TriggerEvents", "trigger_response_events",
           "assess_trigger_response", "StepMetrics", "step_metrics", "assess_step", "STEP_METRICS",
           "LoopMargins", "loop_margins", "assess_margin", "MARGIN_METRICS", "assess_bound"]

# Window bounds and step times are compared with the nanosecond that simulation times resolve to.
_TIME_TOL = 1e-9


@dataclass(frozen=True)
class Outcome:
    """The result of one assessment.

    ``margin`` is the robustness in ``unit``: positive = satisfied with that much room, negative =
    violated by that much, 0 = on the boundary (which may pass or fail: ``x < 1`` at ``x == 1``
    fails). ``worst_time`` is the time [s] of the deciding point of a trace (None when there is no
    trace or no such point), ``measured`` the quantity that was measured, ``detail`` one line for
    a reviewer. ``vacuous`` marks a pass that holds because there was nothing to check (a trigger
    that never occurred)."""

    passed: bool
    margin: float
    worst_time: float | None
    measured: float | None
    unit: str
    detail: str
    vacuous: bool = False


def _num(x: float | None) -> str:
    return "none" if x is None else f"{x:.4g}"


def _with_unit(x: float | None, unit: str) -> str:
    return f"{_num(x)} {unit}" if unit else _num(x)


def _time_vector(t: Any) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size == 0:
        raise AssessmentError(f"the trace has no samples (time vector of shape {t.shape})")
    return t


def _window_mask(t: np.ndarray, window: tuple[float, float] | None) -> np.ndarray:
    """The samples with time in the closed window ``[lo, hi]`` (``hi`` may be inf: to the end). A
    window that reaches outside the trace is an error, not a silently shorter check."""
    if window is None:
        return np.ones(t.shape, dtype=bool)
    try:
        lo, hi = (float(w) for w in window)
    except (TypeError, ValueError):
        raise AssessmentError(f"a window is (start, end) in seconds, got {window!r}") from None
    if not (math.isfinite(lo) and lo <= hi) or math.isnan(hi):
        raise AssessmentError(f"the window [{lo:g}, {hi:g}] s must have a finite start <= end")
    if lo < t[0] - _TIME_TOL or (math.isfinite(hi) and hi > t[-1] + _TIME_TOL):
        raise AssessmentError(f"the window [{lo:g}, {hi:g}] s is not inside the trace [{t[0]:g}, {t[-1]:g}] s")
    mask = (t >= lo - _TIME_TOL) & (t <= hi + _TIME_TOL)
    if not mask.any():
        raise AssessmentError(f"the window [{lo:g}, {hi:g}] s holds no sample")
    return mask


def _window_text(window: tuple[float, float] | None) -> str:
    return "" if window is None else f" in [{_num(window[0])}, {_num(window[1])}] s"


def _need_predicate(expr: Expr, role: str) -> None:
    if not isinstance(expr, Expr) or not expr.is_predicate:
        raise AssessmentError(f"the {role} must be a condition (a comparison), got {str(expr)!r}")


# ---------------------------------------------------------------------------------------------
# predicates over a window


def assess_always(t: Any, expr: Expr, env: Mapping[str, Any], window: tuple[float, float] | None = None,
                  *, unit: str = "") -> Outcome:
    """``expr`` holds at every sample with time in ``window`` (None: the whole trace).

    passed = all of ``expr.value`` in the window; margin = the minimum robustness in the window,
    worst_time its (first) time. measured = the extreme of the bounded quantity when ``expr`` is
    one comparison with a number (``abs(v - v_ref) < 1``: the largest ``abs(v - v_ref)`` in the
    window, :meth:`Expr.bounded_quantity`), else the margin. Temporal operators inside ``expr``
    see the whole trace, not just the window."""
    return _assess_window(t, expr, env, window, unit, always=True)


def assess_eventually(t: Any, expr: Expr, env: Mapping[str, Any], window: tuple[float, float] | None = None,
                      *, unit: str = "") -> Outcome:
    """``expr`` holds at some sample with time in ``window``.

    passed = any of ``expr.value``; margin = the maximum robustness, worst_time the (first) time
    of that best point; measured = the bounded quantity's best value (as :func:`assess_always`,
    the smallest of a quantity bounded from above), else the margin."""
    return _assess_window(t, expr, env, window, unit, always=False)


def _assess_window(t: Any, expr: Expr, env: Mapping[str, Any], window: tuple[float, float] | None, unit: str,
                   always: bool) -> Outcome:
    """always: all samples and the least robust one; eventually: any sample and the most robust."""
    t = _time_vector(t)
    _need_predicate(expr, "expression")
    mask = _window_mask(t, window)
    ok = expr.value(env, t)[mask]
    rob = expr.robustness(env, t)[mask]
    i = int(np.argmin(rob) if always else np.argmax(rob))
    margin, when = float(rob[i]), float(t[mask][i])
    measured, what = _extreme(expr, env, t, mask, worst=always, at=i)
    return Outcome(bool(ok.all() if always else ok.any()), margin, when, margin if measured is None else measured,
                   unit, f"{what}{'min' if always else 'max'} robustness {_with_unit(margin, unit)} at "
                         f"t={_num(when)} s{_window_text(window)}")


def _extreme(expr: Expr, env: Mapping[str, Any], t: np.ndarray, mask: np.ndarray,
             worst: bool, at: int) -> tuple[float | None, str]:
    """The worst (or best) value in the window of the quantity a one-sided comparison bounds, or
    for a range (``0 <= u <= 1``) the quantity's value at the window's sample ``at`` (the least or
    most robust one), and its text for the detail line; (None, "") for any other condition."""
    form = expr.bounded_quantity()
    if form is None:
        ranged = expr.ranged_quantity()
        if ranged is None:
            return None, ""
        values = ranged.value(env, t)[mask]
        lo, hi = float(np.min(values)), float(np.max(values))
        x = float(values[at])
        return x, f"{ranged} = {_num(x)} there, range seen [{_num(lo)}, {_num(hi)}]; "
    quantity, side, bound = form
    values = quantity.value(env, t)[mask]
    take_max = (side == "max") == worst
    x = float(np.max(values) if take_max else np.min(values))
    return x, f"{'max' if take_max else 'min'} {quantity} = {_num(x)} (bound {_num(bound)}); "


# ---------------------------------------------------------------------------------------------
# trigger-response


@dataclass(frozen=True, eq=False)
class TriggerEvents:
    """Per trigger event k (a rising edge of the trigger): its time ``times[k]``, whether the
    response answered (``passed[k]``), the robustness ``robustness[k]`` and the response delay
    ``delays[k]`` [s] (the first t' that starts a good hold, minus ``times[k]``; nan if none)."""

    times: np.ndarray
    passed: np.ndarray
    robustness: np.ndarray
    delays: np.ndarray
    #: the event passed only because the trace ends inside its hold (``t' + hold`` after the
    #: last sample): the run does not show that the response held, so it is no evidence
    inconclusive: np.ndarray | None = None


def _check_duration(what: str, x: float) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise AssessmentError(f"{what} must be a number of seconds, got {x!r}") from None
    if not (math.isfinite(v) and v >= 0):
        raise AssessmentError(f"{what} must be a finite non-negative number of seconds, got {x!r}")
    return v


def trigger_response_events(t: Any, trigger: Expr, response: Expr, env: Mapping[str, Any], within: float,
                            hold: float = 0.0, window: tuple[float, float] | None = None) -> TriggerEvents:
    """The trigger events and how the response answered each (see :func:`assess_trigger_response`).

    A trigger event is a False->True change of ``trigger.value`` between two samples, or the
    first sample if the trigger is already true there; with a ``window``, only the events whose
    time is in it. Event k passes iff some sample t' in [t_k, t_k + within] starts a run of
    ``response`` true at every sample in [t', t' + hold]: that is ``eventually(always(response,
    0, hold), 0, within)`` at t_k, and its robustness is the per-event robustness. Windows that run
    past the end of the trace are cut there (the :mod:`vmodel.expr` rule)."""
    t = _time_vector(t)
    _need_predicate(trigger, "trigger")
    _need_predicate(response, "response")
    within, hold = _check_duration("within", within), _check_duration("hold", hold)
    mask = _window_mask(t, window)
    fired = trigger.value(env, t)
    # A trigger already true at the first sample counts as rising there: the trace starts it.
    rising = fired & ~np.concatenate(([False], fired[:-1]))
    idx = np.flatnonzero(rising & mask)
    held = always(response, 0.0, hold)
    target = eventually(held, 0.0, within)
    if idx.size == 0:
        empty = np.empty(0)
        return TriggerEvents(empty, empty.astype(bool), empty, empty, empty.astype(bool))
    # Every event needs the windows: time must be uniform even if only one sample triggers.
    _, nw = window_samples(0.0, within, sample_period(t))
    held_ok = held.value(env, t)
    passed = target.value(env, t)[idx]
    rob = target.robustness(env, t)[idx]
    delays = np.full(idx.size, np.nan)
    # a start t' whose whole hold lies inside the trace (half a sample of slack for rounding)
    whole_hold = t + hold <= t[-1] + 0.5 * sample_period(t)
    inconclusive = np.zeros(idx.size, dtype=bool)
    for k, i in enumerate(idx):
        answer = held_ok[i:i + nw + 1]
        first = int(np.argmax(answer))
        if answer[first]:
            delays[k] = t[i + first] - t[i]
            inconclusive[k] = not (answer & whole_hold[i:i + nw + 1]).any()
    return TriggerEvents(t[idx], passed, rob, delays, inconclusive)


def assess_trigger_response(t: Any, trigger: Expr, response: Expr, env: Mapping[str, Any], within: float,
                            hold: float = 0.0, window: tuple[float, float] | None = None,
                            *, unit: str = "") -> Outcome:
    """Whenever ``trigger`` becomes true, ``response`` must become true within ``within`` seconds
    and then stay true for ``hold`` seconds.

    passed = every trigger event passes (:func:`trigger_response_events`); margin = the minimum
    per-event robustness (in the unit of the response's comparison), worst_time = the time of
    that worst event; measured = the latest response delay [s] when every event passed (nan when
    one failed: the delays of the others say nothing about it). No event at all: passed, vacuous, margin +inf, measured nan. An event that
    passes only because the trace ends inside its hold is inconclusive, and fails: the run does
    not show the response held."""
    ev = trigger_response_events(t, trigger, response, env, within, hold, window)
    if ev.times.size == 0:
        return Outcome(True, math.inf, None, math.nan, unit,
                       f"vacuous: the trigger {str(trigger)!r} never occurred{_window_text(window)}", vacuous=True)
    k = int(np.argmin(ev.robustness))
    margin, worst = float(ev.robustness[k]), float(ev.times[k])
    good = ev.passed.astype(bool)
    cut = good & ev.inconclusive
    if cut.any():
        first = float(ev.times[np.flatnonzero(cut)[0]])
        return Outcome(False, margin, first, math.nan, unit,
                       f"inconclusive: the trace ends before the {_num(hold)} s hold of the response to the "
                       f"trigger at t={_num(first)} s ({int(cut.sum())} of {ev.times.size} triggers); "
                       "lengthen the scenario")
    latest = float(np.max(ev.delays[good])) if good.any() else math.nan
    n, n_ok = ev.times.size, int(good.sum())
    detail = (f"{n_ok}/{n} triggers answered within {_num(within)} s" + (f" for {_num(hold)} s" if hold else "")
              + f"; worst robustness {_with_unit(margin, unit)} at trigger t={_num(worst)} s"
              + (f"; latest delay {_num(latest)} s" if good.any() else ""))
    # a failing check's measured value is not the delay of some event that passed
    return Outcome(bool(good.all()), margin, worst, latest if good.all() else math.nan, unit, detail)


# ---------------------------------------------------------------------------------------------
# step response


@dataclass(frozen=True)
class StepMetrics:
    """Step-response metrics of one step at ``t_step``; times are measured from ``t_step`` [s],
    overshoot and undershoot are percent of the step size ``|y_final - y_initial|``.

    ``rise_time``: from first reaching ``rise_limits[0]`` to first reaching ``rise_limits[1]`` of the
    step (inf if the upper limit is never reached). ``settling_time``: the first sample after the
    last one outside the band ``|y - y_final| >= settling_band * |step|`` (inf if the last sample is
    outside). ``overshoot``: how far y goes past y_final in the step's direction; ``undershoot``:
    how far it goes the wrong way past y_initial (``undershoot_time`` its time, nan if none).
    ``peak``/``peak_time``: y at the largest ``|y - y_initial|`` after the step (first such sample).
    ``steady_state_error``: ``reference - y[-1]`` if a reference was given, else nan."""

    rise_time: float
    settling_time: float
    overshoot: float
    undershoot: float
    peak: float
    peak_time: float
    steady_state_error: float
    y_initial: float
    y_final: float
    t_step: float
    undershoot_time: float


def _trace_pair(t: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if t.ndim != 1 or y.shape != t.shape or t.size < 2:
        raise AssessmentError(f"a step response needs matching 1-D time and signal of >= 2 samples, "
                              f"got {t.shape} and {y.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise AssessmentError("the time vector must be finite and strictly increasing")
    if not np.all(np.isfinite(y)):
        raise AssessmentError("the step response contains nan or inf")
    return t, y


def step_metrics(t: Any, y: Any, t_step: float, *, y_initial: float | None = None, y_final: float | None = None,
                 settling_band: float = 0.02, rise_limits: tuple[float, float] = (0.1, 0.9),
                 reference: float | None = None) -> StepMetrics:
    """The step metrics of ``y`` for a step at ``t_step`` (definitions in :class:`StepMetrics`).

    ``y_initial`` defaults to y at the last sample at or before ``t_step``, ``y_final`` to ``y[-1]``.
    The samples from ``t_step`` on are shifted to start at time 0 and value 0 and handed to
    ``control.step_info`` with ``yfinal = y_final - y_initial`` (python-control 0.10.2 assumes a
    response from 0 at time 0, and handles a negative final value: that is a downward step)."""
    t, y = _trace_pair(t, y)
    t_step = float(t_step)
    if not (t[0] - _TIME_TOL <= t_step < t[-1]):
        raise AssessmentError(f"the step time {t_step:g} s is not inside the trace [{t[0]:g}, {t[-1]:g}) s")
    if not 0 < settling_band < 1:
        raise AssessmentError(f"settling_band must be in (0, 1), got {settling_band!r}")
    lo, hi = (float(x) for x in rise_limits)
    if not 0 <= lo < hi <= 1:
        raise AssessmentError(f"rise_limits must be 0 <= low < high <= 1, got {rise_limits!r}")
    y0 = float(y[np.flatnonzero(t <= t_step + _TIME_TOL)[-1]]) if y_initial is None else float(y_initial)
    yf = float(y[-1]) if y_final is None else float(y_final)
    step = yf - y0
    if not (math.isfinite(step) and step != 0):
        raise AssessmentError(f"the step from {y0:g} to {yf:g} has no size: step metrics are undefined")
    after = t >= t_step - _TIME_TOL
    ts, ys = t[after] - t_step, y[after] - y0
    sgn = math.copysign(1.0, step)
    up = sgn * ys                                     # the response in the step's direction
    if np.any(up - hi * abs(step) >= 0):
        import control  # lazy: see the module's imports

        info = control.step_info(ys, T=ts, yfinal=step, SettlingTimeThreshold=settling_band,
                                 RiseTimeLimits=(lo, hi))
        rise, settling = info["RiseTime"], info["SettlingTime"]
        overshoot, undershoot, peak_time = info["Overshoot"], info["Undershoot"], info["PeakTime"]
    else:
        # Never reaching the upper rise limit, step_info would index an empty array; the rest
        # follows its definitions (the overshoot is then 0 by definition).
        rise, overshoot = math.inf, 0.0
        outside = np.flatnonzero(np.abs(ys / step - 1) >= settling_band)
        settled = 0 if outside.size == 0 else outside[-1] + 1
        settling = ts[settled] if settled < ts.size else math.nan
        us = ys[int(np.argmin(up))]
        undershoot = -100.0 * us / step if sgn * us < 0 else 0.0
        peak_time = ts[int(np.argmax(np.abs(ys)))]
    settling = math.inf if math.isnan(settling) else float(settling)
    i_peak = int(np.argmax(np.abs(ys)))
    i_under = int(np.argmin(up))
    return StepMetrics(
        rise_time=float(rise), settling_time=settling, overshoot=float(overshoot), undershoot=float(undershoot),
        peak=float(y0 + ys[i_peak]), peak_time=float(peak_time),
        steady_state_error=math.nan if reference is None else float(reference) - float(y[-1]),
        y_initial=y0, y_final=yf, t_step=t_step,
        undershoot_time=float(ts[i_under]) if undershoot > 0 else math.nan)


#: metric -> (what a reviewer reads, unit: "s", "%" or None for the signal's unit)
STEP_METRICS: dict[str, tuple[str, str | None]] = {
    "rise_time": ("rise time", "s"), "settling_time": ("settling time", "s"), "overshoot": ("overshoot", "%"),
    "undershoot": ("undershoot", "%"), "peak": ("peak", None), "peak_time": ("peak time", "s"),
    "steady_state_error": ("|steady-state error|", None)}


def _bounded(measured: float, minimum: float | None, maximum: float | None,
             unit: str = "") -> tuple[bool, float, str]:
    """(passed, margin, relation text) of ``minimum <= measured <= maximum`` (bounds inclusive)."""
    if minimum is None and maximum is None:
        raise AssessmentError("a bound needs a minimum, a maximum or both")
    if minimum is not None and maximum is not None and minimum > maximum:
        raise AssessmentError(f"the minimum {minimum:g} is above the maximum {maximum:g}")
    if math.isnan(measured):
        return False, -math.inf, "is nan"
    margins = []
    if maximum is not None:
        margins.append((maximum - measured, f"{'<=' if measured <= maximum else '>'} {_with_unit(maximum, unit)}"))
    if minimum is not None:
        margins.append((measured - minimum, f"{'>=' if measured >= minimum else '<'} {_with_unit(minimum, unit)}"))
    margin, relation = min(margins, key=lambda m: m[0])
    return margin >= 0, float(margin), relation


def assess_step(t: Any, y: Any, t_step: float, metric: str, *, minimum: float | None = None,
                maximum: float | None = None, reference: float | None = None, unit: str = "",
                **step_kwargs: Any) -> Outcome:
    """One step metric (a :data:`STEP_METRICS` key) against ``minimum``/``maximum`` (inclusive).

    margin = the smaller of ``maximum - measured`` and ``measured - minimum``; unit = "s" for
    times, "%" for over/undershoot, else ``unit`` (the signal's). ``steady_state_error`` is
    ``|reference - y[-1]|`` and needs ``reference``. worst_time: the peak for overshoot and peak,
    the undershoot's sample for undershoot, ``t_step + settling_time`` for settling, the end of
    the rise for rise time, ``t_step + peak_time`` for peak time, the last sample for the error.

    A rise or settling that does not happen within the trace has ``measured = inf``; its margin
    against a maximum is then ``min(maximum - (t_end - t_step), 0)``: the trace shows the time
    exceeds ``t_end - t_step``, so it is violated by at least that much (and by an unknown amount,
    reported as 0, if the trace is shorter than the limit); it fails."""
    if metric not in STEP_METRICS:
        raise AssessmentError(f"unknown step metric {metric!r}; the metrics are {', '.join(STEP_METRICS)}")
    what, metric_unit = STEP_METRICS[metric]
    out_unit = unit if metric_unit is None else metric_unit
    m = step_metrics(t, y, t_step, reference=reference, **step_kwargs)
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if metric == "steady_state_error":
        if reference is None:
            raise AssessmentError("the steady-state error needs a reference value")
        measured = abs(m.steady_state_error)
    else:
        measured = getattr(m, metric)
    passed, margin, relation = _bounded(measured, minimum, maximum, out_unit)
    if math.isinf(measured):
        observed = float(t[-1]) - m.t_step
        if maximum is not None:
            # A finite margin: the trace proves the time exceeds `observed`, nothing more.
            passed, margin = False, min(maximum - observed, 0.0)
        limit = f"; maximum {_num(maximum)} s" if maximum is not None else f" {relation}"
        detail = f"{what} > {_num(observed)} s (not reached by the end of the trace){limit}"
    else:
        detail = f"{what} {_with_unit(measured, out_unit)} {relation}"
    worst: float | None
    if metric in ("overshoot", "peak", "peak_time"):
        worst = m.t_step + m.peak_time
    elif metric == "undershoot":
        worst = m.t_step + m.undershoot_time if m.undershoot > 0 else None
    elif metric == "settling_time":
        worst = m.t_step + m.settling_time if math.isfinite(m.settling_time) else float(t[-1])
    elif metric == "rise_time":
        worst = _rise_end(t, y, m, step_kwargs.get("rise_limits", (0.1, 0.9))[1])
    else:
        worst = float(t[-1])
    return Outcome(passed, margin, worst, measured, out_unit, detail)


def _rise_end(t: np.ndarray, y: np.ndarray, m: StepMetrics, high: float) -> float | None:
    """The time the response first reaches ``high`` of the step (the end of the rise), or None."""
    step = m.y_final - m.y_initial
    after = t >= m.t_step - _TIME_TOL
    reached = np.flatnonzero(np.sign(step) * (y[after] - m.y_initial - high * step) >= 0)
    return float(t[after][reached[0]]) if reached.size else None


# ---------------------------------------------------------------------------------------------
# frequency domain


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of an open loop L (negative unity feedback), in the units engineers quote.

    ``gain_margin_db``: 20 log10 of the gain margin (inf if the phase never crosses -180 deg);
    ``phase_margin_deg`` (inf if |L| never crosses 1); ``gain_crossover``: the frequency [rad/s]
    where |L| = 1 (nan if none); ``phase_crossover``: where the phase is -180 deg (nan if none);
    ``bandwidth``: the first frequency [rad/s] where the closed loop ``L / (1 + L)`` drops 3 dB
    below its DC gain (inf if never); ``closed_loop_stable``: all closed-loop poles strictly stable."""

    gain_margin_db: float
    phase_margin_deg: float
    gain_crossover: float
    phase_crossover: float
    bandwidth: float
    closed_loop_stable: bool


def _bandwidth(closed: control.LTI, dbdrop: float = -3.0) -> float:
    import control  # lazy: see the module's imports
    import scipy.optimize

    if closed.isctime():
        return float(control.bandwidth(closed, dbdrop))
    # python-control 0.10.2 evaluates a discrete system at z = j*w in bandwidth() (fixed upstream,
    # python-control PR #1212), so do what it does on the unit circle, z = exp(j*w*dt), up to Nyquist.
    dt = float(closed.dt)
    dc = abs(complex(closed.dcgain()))
    if not math.isfinite(dc):
        return math.nan
    level = dc * 10 ** (dbdrop / 20)
    nyquist = math.pi / dt
    w = np.concatenate(([0.0], np.logspace(math.log10(nyquist) - 6, math.log10(nyquist), 4000)))
    mag = np.abs(closed(np.exp(1j * w * dt)))
    below = np.flatnonzero(mag < level)
    if below.size == 0:
        return math.inf
    lo, hi = w[below[0] - 1], w[below[0]]
    return float(scipy.optimize.brentq(lambda x: abs(closed(np.exp(1j * x * dt))) - level, lo, hi, xtol=1e-12))


def loop_margins(loop: control.LTI) -> LoopMargins:
    """The margins of a SISO open loop (continuous or discrete ``control`` system): from
    ``control.stability_margins(loop)`` and the bandwidth of ``control.feedback(loop, 1)``; for a
    discrete loop a phase crossover exactly at the Nyquist frequency is included (python-control
    misses it)."""
    import control  # lazy: see the module's imports

    if not isinstance(loop, control.LTI) or not loop.issiso():
        raise AssessmentError(f"loop margins need a SISO python-control LTI system, got {type(loop).__name__}")
    if loop.isdtime() and loop.dt is True:
        raise AssessmentError("a discrete loop needs a sampling time (dt) for margins in rad/s")
    with warnings.catch_warnings():
        # python-control says when it switches from the polynomial to the frequency-response
        # method for accuracy; that is its business, not a finding about the loop
        warnings.filterwarnings("ignore", message="stability_margins: Falling back", category=UserWarning)
        gm, pm, _, wpc, wgc, _ = control.stability_margins(loop)
    gm, pm, wpc = float(gm), float(pm), float(wpc)
    if loop.isdtime() and math.isinf(gm):
        # A discrete loop's phase can reach -180 deg exactly at the Nyquist frequency (z = -1),
        # the end of the frequency axis, where control 0.10.2 finds no crossing and reports an
        # infinite gain margin (a ZOH-sampled lag times a PI does this). L(-1) is real; negative
        # means a phase crossover there, with the gain margin -1 / L(-1).
        at_nyquist = complex(loop(-1.0))
        if at_nyquist.real < 0 and abs(at_nyquist.imag) <= 1e-9 * abs(at_nyquist.real):
            gm, wpc = -1.0 / at_nyquist.real, math.pi / float(loop.dt)
    closed = control.feedback(loop, 1)
    poles = np.asarray(closed.poles())
    stable = bool(np.all(np.abs(poles) < 1) if closed.isdtime() else np.all(poles.real < 0))
    gm_db = math.inf if math.isinf(gm) else (20 * math.log10(gm) if gm > 0 else -math.inf)
    return LoopMargins(gm_db, pm, float(wgc), float(wpc), _bandwidth(closed), stable)


#: metric -> (LoopMargins field, what a reviewer reads, unit, the frequency that goes with it)
MARGIN_METRICS: dict[str, tuple[str, str, str, str | None]] = {
    "gain_margin": ("gain_margin_db", "gain margin", "dB", "phase_crossover"),
    "phase_margin": ("phase_margin_deg", "phase margin", "deg", "gain_crossover"),
    "bandwidth": ("bandwidth", "closed-loop bandwidth", "rad/s", None)}


def assess_margin(loop: control.LTI, metric: str, minimum: float | None = None,
                  maximum: float | None = None) -> Outcome:
    """A loop margin (a :data:`MARGIN_METRICS` key) against ``minimum``/``maximum``. An infinite
    gain margin stays inf (margin inf). A closed loop that is unstable fails with margin -inf
    whatever the margins say: margins of an unstable loop are no evidence."""
    if metric not in MARGIN_METRICS:
        raise AssessmentError(f"unknown margin metric {metric!r}; the metrics are {', '.join(MARGIN_METRICS)}")
    attr, what, unit, freq = MARGIN_METRICS[metric]
    lm = loop_margins(loop)
    measured = float(getattr(lm, attr))
    passed, margin, relation = _bounded(measured, minimum, maximum, unit)
    at = f" at {_num(getattr(lm, freq))} rad/s" if freq and math.isfinite(getattr(lm, freq)) else ""
    detail = f"{what} {_with_unit(measured, unit)}{at} {relation}"
    if not lm.closed_loop_stable:
        passed, margin = False, -math.inf
        detail += "; the closed loop is unstable"
    return Outcome(passed, margin, None, measured, unit, detail)


# ---------------------------------------------------------------------------------------------
# a plain number


def assess_bound(measured: float, *, minimum: float | None = None, maximum: float | None = None,
                 unit: str = "", what: str = "") -> Outcome:
    """``minimum <= measured <= maximum`` (bounds inclusive, either may be omitted): margin = the
    smaller of ``maximum - measured`` and ``measured - minimum``; a nan measurement fails with
    margin -inf."""
    try:
        x = float(measured)
    except (TypeError, ValueError):
        raise AssessmentError(f"{what or 'the measurement'} must be a number, got {measured!r}") from None
    passed, margin, relation = _bounded(x, minimum, maximum, unit)
    return Outcome(passed, margin, None, x, unit, f"{what or 'value'} {_with_unit(x, unit)} {relation}")
