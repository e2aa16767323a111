"""Drawing traces that may hold infinities or NaN (a diverged simulation) without crashing.

matplotlib cannot scale an axis to an infinite value or to a finite range whose width overflows
(``1e308`` next to ``-1e308``): it raises deep inside its layout code. :func:`draw_trace` therefore
draws only the *plottable* samples (finite, and at most :data:`PLOT_MAX` in magnitude) as a line,
with gaps where the others are, and marks every other sample at the edge of the axis, at its time:
``^`` at the top for ``+inf`` (or above ``PLOT_MAX``), ``v`` at the bottom for ``-inf`` (or below
``-PLOT_MAX``), ``x`` at the bottom for NaN, each kind with a legend entry saying it is not drawn.
The markers sit in axes coordinates, so they stay at the edge whatever the scale of the finite part.

:func:`result_figure` draws a simulation result (``SimResult.plot``): a
``matplotlib.figure.Figure`` made directly, never through ``pyplot``, so the user's backend and
pyplot's figure list are left alone; long traces are thinned by :func:`envelope` for drawing.
:func:`plot_format` maps a file name to the format it asks for (:data:`PLOT_FORMATS`).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

import numpy as np

from mbd.errors import PlotError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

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


#: the file formats a plot is written in, by file-name suffix (case-insensitive)
PLOT_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
#: at most this many points per trace are drawn (:func:`envelope`): some 4 per pixel column of the
#: plot at 100 dpi, more than the eye resolves, and a 100 s run at 1 ms draws 40 times faster
MAX_DRAWN_POINTS = 4000


def plot_format(path: "str | os.PathLike[str]") -> str:
    """The format that ``path``'s suffix asks for (``"png"``, ``"pdf"`` or ``"svg"``); a
    :class:`~mbd.errors.PlotError` naming the path and the supported suffixes otherwise."""
    suffix = Path(path).suffix
    fmt = PLOT_FORMATS.get(suffix.lower())
    if fmt is None:
        what = f"the suffix {suffix!r}" if suffix else "no suffix"
        raise PlotError(f"{os.fspath(path)}: cannot write a plot with {what}; supported: "
                        f"{', '.join(PLOT_FORMATS)}")
    return fmt


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_DRAWN_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` thinned to at most about ``max_points`` samples for drawing: the samples are cut
    into ``max_points // 2`` consecutive buckets and each bucket keeps its minimum and its maximum,
    in time order, so that every extremum (a peak, a spike, a saturation, a single-sample glitch)
    is still drawn; the first and the last sample are always kept. NaN is never a bucket's
    minimum or maximum unless the whole bucket is NaN, and then the bucket keeps a NaN (a gap in
    the line stays a gap). Shorter traces are returned unchanged."""
    n = len(y)
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    size = -(-n // buckets)
    rows = -(-n // size)
    pad = rows * size - n
    # NaN counts as +inf for the minimum and -inf for the maximum (and so does the padding of the
    # last bucket): chosen only where a whole bucket is NaN, and then its first sample
    nan = np.isnan(y)
    lo_v = np.concatenate((np.where(nan, np.inf, y), np.full(pad, np.inf)))
    hi_v = np.concatenate((np.where(nan, -np.inf, y), np.full(pad, -np.inf)))
    base = np.arange(rows) * size
    lo = base + lo_v.reshape(rows, size).argmin(axis=1)
    hi = base + hi_v.reshape(rows, size).argmax(axis=1)
    keep = np.unique(np.concatenate(([0, n - 1], np.minimum(lo, n - 1), np.minimum(hi, n - 1))))
    return t[keep], y[keep]


def result_figure(time: np.ndarray, signals: Mapping[str, np.ndarray], units: Mapping[str, str | None],
                  stepped: Sequence[str] = (), title: str = "") -> "Figure":
    """A figure of ``signals`` over ``time``: one subplot per unit (signals sharing a unit share
    an axis, the units in the order of their first signal), the ``stepped`` signals drawn as
    steps (integer and boolean signals), non-finite samples marked at the axis edge
    (:func:`draw_trace`), each trace thinned by :func:`envelope`. The figure is a
    ``matplotlib.figure.Figure`` not registered with pyplot: closing it is not needed, and it
    can be shown with ``fig.show()`` only when attached to a canvas by the caller."""
    from matplotlib.figure import Figure  # here: matplotlib costs a third of a second to import

    groups: dict[str, list[str]] = {}
    for n in signals:
        groups.setdefault(units.get(n) or "-", []).append(n)
    rows = max(len(groups), 1)
    height = 2.2 * rows + 0.8
    fig = Figure(figsize=(9, height), dpi=100)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    # fixed margins (in inches) instead of tight_layout, which draws the whole figure once more
    fig.subplots_adjust(left=0.9 / 9, right=1 - 0.25 / 9, bottom=0.5 / height, top=1 - 0.45 / height,
                        hspace=0.25)
    for ax, (unit, members) in zip(axes, groups.items()):
        for n in members:
            draw_trace(ax, time, signals[n], label=n, thin=envelope,
                       drawstyle="steps-post" if n in stepped else "default")
        ax.set_ylabel(unit)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return fig
