"""Plotting a result (mbd/plotting.py, SimResult.plot): the figure returned, the user's backend
left alone, the format the file name asks for, long traces thinned without losing an extremum."""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from mbd.errors import PlotError
from mbd.plotting import MAX_DRAWN_POINTS, envelope, plot_format
from mbd.simulate import SimResult
from mbd.types import DOUBLE, parse_type

ROOT = Path(__file__).resolve().parents[2]


def _result(n: int = 50) -> SimResult:
    t = np.arange(n) * 0.01
    signals = {"v": np.sin(t), "u": np.cos(t), "flag": (t > 0.2).astype(float)}
    types = {"v": DOUBLE, "u": DOUBLE, "flag": parse_type("boolean")}
    return SimResult(t, signals, dict(signals), {"v": "m/s", "u": "1", "flag": None}, types, "float", {}, "demo")


def test_plot_returns_a_figure_without_writing_when_no_path_is_given(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    monkeypatch.chdir(tmp_path)
    fig = _result().plot()
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3  # one subplot per unit: m/s, 1, and "-" for the unitless flag
    assert [ax.get_ylabel() for ax in fig.axes] == ["m/s", "1", "-"]
    assert list(tmp_path.iterdir()) == []


def test_plot_writes_png_pdf_and_svg_by_the_suffix(tmp_path):
    r = _result()
    for name in ("p.png", "p.PDF", "p.svg"):
        assert r.plot(tmp_path / name) is not None
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "p.PDF").read_bytes()[:5] == b"%PDF-"
    root = ET.parse(tmp_path / "p.svg").getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.PDF", "p.png", "p.svg"]  # no temporary left


@pytest.mark.parametrize("name", ["plot.jpg2", "plot", "plot.png.txt"])
def test_an_unknown_suffix_is_refused_naming_the_path_and_the_formats(tmp_path, name):
    with pytest.raises(PlotError) as err:
        _result().plot(tmp_path / name)
    msg = str(err.value)
    assert str(tmp_path / name) in msg and ".png, .pdf, .svg" in msg
    assert list(tmp_path.iterdir()) == []
    assert plot_format("a/b.Svg") == "svg"


def test_plot_leaves_the_users_backend_and_pyplot_alone(tmp_path):
    # in a child: the backend is the user's choice (here svg, not Agg) and pyplot must not see
    # the figure (it would be shown by plt.show() and never freed)
    script = f"""
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from mbd.simulate import SimResult
from mbd.types import DOUBLE
before = matplotlib.get_backend()
r = SimResult(np.arange(5.0), {{"y": np.arange(5.0)}}, {{"y": np.arange(5.0)}}, {{"y": None}}, {{"y": DOUBLE}}, "float")
fig = r.plot({str(tmp_path / "p.png")!r})
assert matplotlib.get_backend() == before == "svg", (before, matplotlib.get_backend())
assert plt.get_fignums() == [], plt.get_fignums()
print("ok")
"""
    env = dict(os.environ, MPLBACKEND="svg", PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


def test_the_envelope_keeps_every_extremum_and_the_ends():
    rng = np.random.default_rng(7)
    n = 100_001
    t = np.arange(n) * 1e-3
    y = rng.normal(size=n)
    y[12_345], y[77_777] = 50.0, -60.0        # single-sample spikes
    y[40_000:40_010] = np.nan                 # a gap
    td, yd = envelope(t, y)
    assert len(yd) <= MAX_DRAWN_POINTS + 2 and td[0] == t[0] and td[-1] == t[-1]
    assert np.all(np.diff(td) > 0)                     # in time order, no sample twice
    # every drawn point is a sample, and each bucket's extremes are among them
    idx = np.searchsorted(t, td)
    assert np.array_equal(t[idx], td) and np.array_equal(yd, y[idx], equal_nan=True)
    size = -(-n // (MAX_DRAWN_POINTS // 2))
    for start in range(0, n, size):
        seg = y[start:start + size]
        kept = yd[(td >= t[start]) & (td <= t[min(start + size, n) - 1])]
        assert np.nanmax(seg) in kept and np.nanmin(seg) in kept
    assert {50.0, -60.0} <= set(yd.tolist())
    short = np.arange(10.0)
    assert envelope(short, short)[1] is short


def test_the_envelope_keeps_an_all_nan_bucket_as_a_gap():
    n = 20_000
    t = np.arange(n, dtype=float)
    y = np.ones(n)
    y[5_000:6_000] = np.nan                   # wider than a bucket (10 samples)
    _, yd = envelope(t, y)
    assert np.isnan(yd).any() and np.nanmax(yd) == 1.0
