"""sil.baseline: a stored run is checked against a new one of the same code bit for bit (stored
integers) and within 4 ulps (doubles), not within the MIL-float tolerance.

The reference run is MIL-fixed of a cruise control scenario (the checking code does not care which
implementation made the traces, and no C needs compiling); every expectation is derived from that
run's own arrays, perturbed here by hand."""
from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mbd.errors import SilError
from mbd.simulate import SimResult, Simulator
from mbd.types import parse_type
from models import cruise_control as cc
from sil.baseline import BaselineError, baseline_path, check_baseline, load_baseline, save_baseline
from sil.compare import BASELINE_ULPS

MODULE, SCENARIO = "models.cruise_control", "hill_4deg"


@pytest.fixture(scope="module")
def run() -> SimResult:
    sc = cc.SCENARIOS[SCENARIO]
    return Simulator(sc.build(), mode="fixed", dt=sc.dt).run(2.0)


@pytest.fixture
def root(tmp_path, run):
    save_baseline(run, MODULE, SCENARIO, tmp_path)
    return tmp_path


def _copy(run: SimResult) -> SimResult:
    return SimResult(run.time.copy(), {n: v.copy() for n, v in run.signals.items()},
                     {n: v.copy() for n, v in run.stored.items()}, dict(run.units), dict(run.types), run.mode,
                     copy.deepcopy(run.final_states), run.name)


def _moving_sample(x: np.ndarray) -> int:
    """A sample in the middle of the run (not t = 0, where both runs start from the same state)."""
    return len(x) // 2 + 17


def test_the_same_run_passes_bit_for_bit(run, root):
    cmp = check_baseline(run, MODULE, SCENARIO, root)
    assert cmp.ok and cmp.kind == "baseline" and cmp.first_divergence is None
    assert all(s.max_error == 0.0 and s.differing == 0 for s in cmp.signals)
    assert {s.name: s.ulps for s in cmp.signals} == {"v": BASELINE_ULPS, "v_ref": BASELINE_ULPS,
                                                     "throttle": None, "grade": BASELINE_ULPS}


def test_one_lsb_of_a_fixed_point_signal_fails_naming_signal_time_and_both_values(run, root):
    got = _copy(run)
    k = _moving_sample(got.stored["throttle"])
    lsb = 2.0 ** -parse_type(cc.THROTTLE_TYPE).frac
    ref_stored = int(run.stored["throttle"][k])
    got.stored["throttle"][k] += 1
    got.signals["throttle"][k] += lsb
    cmp = check_baseline(got, MODULE, SCENARIO, root)
    assert not cmp.ok
    bad = [s for s in cmp.signals if not s.ok]
    assert [s.name for s in bad] == ["throttle"] and bad[0].differing == 1
    d = cmp.first_divergence
    assert (d.signal, d.time, d.reference_stored, d.value_stored) == ("throttle", run.time[k], ref_stored,
                                                                       ref_stored + 1)
    assert d.reference == run.signals["throttle"][k] and d.value == run.signals["throttle"][k] + lsb
    text = cmp.table()
    assert f"throttle at t={run.time[k]:g} s" in text and f"stored {ref_stored} vs {ref_stored + 1}" in text


@pytest.mark.parametrize("steps, ok", [(1, True), (BASELINE_ULPS, True), (BASELINE_ULPS + 1, False),
                                       (100, False)])
def test_a_double_may_move_a_few_ulps_and_no_more(run, root, steps, ok):
    got = _copy(run)
    k = _moving_sample(got.signals["v"])
    x = got.signals["v"][k]
    for _ in range(steps):
        x = np.nextafter(x, np.inf)
    got.signals["v"][k] = got.stored["v"][k] = x
    cmp = check_baseline(got, MODULE, SCENARIO, root)
    assert cmp.ok is ok, cmp.table()
    if not ok:
        d = cmp.first_divergence
        assert (d.signal, d.time, d.reference, d.value) == ("v", run.time[k], run.signals["v"][k], x)
        assert d.reference_stored is None  # a double has no stored integer apart from its value


def test_a_nan_in_a_double_signal_equals_a_nan_of_the_baseline(run, tmp_path):
    with_nan = _copy(run)
    with_nan.signals["grade"][5:9] = with_nan.stored["grade"][5:9] = np.nan
    save_baseline(with_nan, MODULE, SCENARIO, tmp_path)
    assert check_baseline(_copy(with_nan), MODULE, SCENARIO, tmp_path).ok
    cmp = check_baseline(run, MODULE, SCENARIO, tmp_path)  # a number where the baseline has NaN
    assert not cmp.ok and cmp.first_divergence.signal == "grade" and cmp.first_divergence.time == run.time[5]


def test_a_missing_baseline_or_another_type_is_a_baseline_error(run, root, tmp_path):
    with pytest.raises(BaselineError, match="no baseline .*--update-baseline"):
        check_baseline(run, MODULE, "no_such_scenario", root)
    retyped = _copy(run)
    retyped.types["throttle"] = parse_type("sfix16_En12")
    with pytest.raises(BaselineError, match="signal throttle is sfix16_En14 in the baseline but sfix16_En12"):
        check_baseline(retyped, MODULE, SCENARIO, root)
    shorter = SimResult(run.time[:-1], {n: v[:-1] for n, v in run.signals.items()},
                        {n: v[:-1] for n, v in run.stored.items()}, dict(run.units), dict(run.types), run.mode)
    with pytest.raises(BaselineError, match="time axis differs"):
        check_baseline(shorter, MODULE, SCENARIO, root)
    assert issubclass(BaselineError, SilError) and baseline_path(MODULE, SCENARIO, root).is_file()


# ===================================================================== the committed baselines themselves
COMMITTED_ROOT = Path(__file__).resolve().parents[2] / "sil" / "baselines"
COMMITTED = sorted((COMMITTED_ROOT / MODULE).glob("*.npz"))


def test_every_scenario_has_a_committed_baseline():
    assert [p.stem for p in COMMITTED] == sorted(cc.SCENARIOS)


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: p.stem)
def test_a_committed_baseline_is_checked_on_its_stored_integers(path):
    """The committed files (what ``mbd sil --check-baseline`` and tests/sil/test_harness.py check
    SIL against) keep every fixed-point signal as stored integers, and the check holds them to
    the bit: one LSB more in one stored sample of any of them fails, naming the signal, the time
    and both stored values. (How far a double may move: the tests above.)"""
    stored = load_baseline(path, SimpleNamespace(units={}, name=path.stem))
    fixed = [n for n in stored.names if stored.types[n].is_fixed]
    doubles = [n for n in stored.names if stored.types[n].is_float]
    assert fixed and doubles, stored.types
    for n in fixed:
        assert stored.stored[n].dtype.kind in "iu", (n, stored.stored[n].dtype)
    same = check_baseline(_copy(stored), MODULE, path.stem, COMMITTED_ROOT)
    assert same.ok and all(s.differing == 0 for s in same.signals), same.table()
    assert {s.name: s.ulps for s in same.signals} == {**{n: None for n in fixed}, **{n: BASELINE_ULPS for n in doubles}}
    for n in fixed:
        got = _copy(stored)
        k = _moving_sample(got.stored[n])
        ref_stored = int(stored.stored[n][k])
        got.stored[n][k] += 1
        got.signals[n][k] += 2.0 ** -stored.types[n].frac
        cmp = check_baseline(got, MODULE, path.stem, COMMITTED_ROOT)
        assert [s.name for s in cmp.signals if not s.ok] == [n], cmp.table()
        d = cmp.first_divergence
        assert (d.signal, d.time, d.reference_stored, d.value_stored) == (n, stored.time[k], ref_stored,
                                                                           ref_stored + 1)


def test_a_baseline_file_gets_the_ordinary_permissions(run, tmp_path):
    """save_baseline wrote through mkstemp and left the file 0600 (unreadable to the rest of a team
    sharing the checkout)."""
    import os
    import stat

    old = os.umask(0o027)
    try:
        path = save_baseline(run, MODULE, SCENARIO, tmp_path)
        (tmp_path / "reference").write_text("")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE((tmp_path / "reference").stat().st_mode) == 0o640
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]
