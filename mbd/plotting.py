"""Drawing traces that may hold infinities or NaN (a diverged simulation) without crashing.

matplotlib cannot scale an axis to an infinite value or to a finite range whose width overflows
(``1e308`` next to ``-1e308``): it raises deep inside its layout code. :func:`draw_trace` therefore
draws only the *plottable* samples (finite, and at most :data:`PLOT_MAX` in magnitude) as a line,
with gaps where the others are, and marks every other sample at the edge of the axis, at its time:
``^`` at the top for ``+inf`` (or above ``PLOT_MAX``), ``v`` at the bottom for ``-inf`` (or below
``-PLOT_MAX``), ``x`` at the bottom for NaN, each kind with a legend entry saying it is not drawn.
The markers sit in axes coordinates, so they stay at the edge whatever the scale of the finite part.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

#: the largest magnitude drawn as a value: beyond it matplotlib's scale arithmetic can overflow
PLOT_MAX = 1e300
#: at most this many edge markers per kind and trace (the first and last are always among them)
MAX_MARKERS = 2000

#: kind -> (marker, y in axes coordinates, legend text)
_MARKS = {"+inf": ("^", 1.0, f"+inf or > {PLOT_MAX:g}"), "-inf": ("v", 0.0, f"-inf or < {-PLOT_MAX:g}"),
          "NaN": ("x", 0.0, "NaN")}


def non_finite_kinds(y: np.ndarray) -> dict[str, np.ndarray]:
    """The unplottable samples of ``y`` by kind, as boolean masks: ``"+inf"`` (``+inf`` or above
    :data:`PLOT_MAX`), ``"-inf"`` (likewise below), ``"NaN"``; kinds with no sample are left out."""
    y = np.asarray(y, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        masks = {"+inf": y > PLOT_MAX, "-inf": y < -PLOT_MAX, "NaN": np.isnan(y)}
    return {k: m for k, m in masks.items() if m.any()}


def first_non_finite(t: np.ndarray, y: np.ndarray) -> tuple[float, str] | None:
    """``(time, kind)`` of the first sample of ``y`` that is not finite (``"inf"``, ``"-inf"`` or
    ``"NaN"``), None when every sample is finite. Large finite values do not count."""
    y = np.asarray(y, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(y))
    if bad.size == 0:
        return None
    k = int(bad[0])
    kind = "NaN" if np.isnan(y[k]) else ("inf" if y[k] > 0 else "-inf")
    return float(np.asarray(t, dtype=np.float64)[k]), kind


def draw_trace(ax, t: np.ndarray, y: np.ndarray, *, label: str,
               thin: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
               **style) -> dict[str, float]:
    """Plot ``y`` over ``t`` on ``ax`` (``style`` goes to ``ax.plot``), its unplottable samples
    as gaps in the line and as markers at the axis edge (module docstring). ``thin(t, y)`` may
    reduce the points of the line for drawing; the markers are placed from every sample.
    Returns kind -> the time of the first sample of that kind (empty when all are drawn)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    kinds = non_finite_kinds(y)
    drawn = y
    if kinds:
        drawn = y.copy()
        for mask in kinds.values():
            drawn[mask] = np.nan        # a gap in the line
    td, yd = thin(t, drawn) if thin is not None else (t, drawn)
    (line,) = ax.plot(td, yd, label=label, **style)
    first: dict[str, float] = {}
    for kind, mask in kinds.items():
        idx = np.flatnonzero(mask)
        first[kind] = float(t[idx[0]])
        if idx.size > MAX_MARKERS:
            idx = idx[np.linspace(0, idx.size - 1, MAX_MARKERS).astype(int)]
        marker, y_axes, text = _MARKS[kind]
        # x in data, y in axes coordinates: at the edge, and not part of the autoscaling
        ax.plot(t[idx], np.full(idx.size, y_axes), linestyle="none", marker=marker, markersize=6,
                color=line.get_color(), clip_on=False, transform=ax.get_xaxis_transform(),
                label=f"{label}: {text} (not drawn; from t = {first[kind]:g} s)")
    return first
