"""sil.compare's tolerance margin: the worst point of a tolerance comparison, in LSBs."""
from __future__ import annotations

import numpy as np
import pytest

from mbd.simulate import SimResult
from mbd.types import parse_type
from sil.compare import TOLERANCE_LSB, compare_tolerance, tolerance_margin


def result(signals: dict[str, np.ndarray], types: dict[str, str]) -> SimResult:
    t = np.arange(len(next(iter(signals.values())))) * 0.01
    return SimResult(t, signals, dict(signals), {n: None for n in signals}, {n: parse_type(types[n]) for n in signals},
                     "test")


def test_the_margin_is_the_smallest_room_under_the_bound_in_lsb():
    lsb = 2.0 ** -8
    ref_y = np.array([0.0, 1.0, 2.0, 0.5])
    got_y = ref_y + np.array([0.0, 10, -40, 5]) * lsb
    ref = result({"y": ref_y, "src": np.zeros(4)}, {"y": "sfix16_En8", "src": "double"})
    got = result({"y": got_y, "src": np.zeros(4)}, {"y": "sfix16_En8", "src": "double"})
    tolerances = {"y": (TOLERANCE_LSB * lsb, 0.01), "src": (0.0, 0.01)}
    m = tolerance_margin(ref, got, tolerances)
    # by hand: the bound is max(64 LSB, 1 % of |ref|) = 64 LSB everywhere (1 % of 2.0 is 5.1 LSB)
    room = TOLERANCE_LSB - np.array([0.0, 10, 40, 5])
    assert m.signal == "y" and m.margin_lsb == pytest.approx(room.min()) and m.time == pytest.approx(0.02)
    assert m.error == pytest.approx(40 * lsb) and m.lsb == lsb
    # the source signal has no LSB: its zero relative bound at 0 says nothing, and is left out
    assert compare_tolerance(ref, got, tolerances).ok


def test_a_violation_gives_a_negative_margin():
    lsb = 2.0 ** -4
    ref = result({"u": np.array([0.0, 0.0])}, {"u": "sfix16_En4"})
    got = result({"u": np.array([0.0, 70 * lsb])}, {"u": "sfix16_En4"})
    m = tolerance_margin(ref, got, {"u": (TOLERANCE_LSB * lsb, 0.0)})
    assert m.margin_lsb == pytest.approx(TOLERANCE_LSB - 70)
    assert not compare_tolerance(ref, got, {"u": (TOLERANCE_LSB * lsb, 0.0)}).ok
