"""Lookup tables: expected values from the interpolation formula, evaluated exactly with Fractions
(fixed point) or with numpy (double), applied to the logged inputs."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from mbd.blocks import Constant, Lookup1D, Lookup2D, PiecewiseLinear
from mbd.errors import ParameterError

from support.block_harness import exact, run, sweep
from mbd.types import parse_type


def q_nearest(x: float, tname: str) -> Fraction:
    """Offline parameter quantization: nearest (ties up), saturated."""
    t = parse_type(tname)
    q = math.floor(Fraction(x) * Fraction(2) ** t.frac + Fraction(1, 2))
    q = min(max(q, t.min_stored), t.max_stored)
    return Fraction(q) / Fraction(2) ** t.frac


def out_q(x: Fraction, tname: str, rnd: str) -> Fraction:
    t = parse_type(tname)
    s = x * Fraction(2) ** t.frac
    q = {"floor": math.floor(s), "ceiling": math.ceil(s), "nearest": math.floor(s + Fraction(1, 2))}[rnd]
    q = min(max(q, t.min_stored), t.max_stored)
    return Fraction(q) / Fraction(2) ** t.frac


def interp1(x, bp, tab):
    x = min(max(x, bp[0]), bp[-1])
    i = max(j for j in range(len(bp) - 1) if bp[j] <= x)
    return tab[i] + (x - bp[i]) * (tab[i + 1] - tab[i]) / (bp[i + 1] - bp[i])


def interp2(x, y, bx, by, tab):
    x = min(max(x, bx[0]), bx[-1])
    y = min(max(y, by[0]), by[-1])
    i = max(j for j in range(len(bx) - 1) if bx[j] <= x)
    j = max(k for k in range(len(by) - 1) if by[k] <= y)
    ux = (x - bx[i]) / (bx[i + 1] - bx[i])
    uy = (y - by[j]) / (by[j + 1] - by[j])
    return ((1 - ux) * (1 - uy) * tab[i][j] + ux * (1 - uy) * tab[i + 1][j]
            + (1 - ux) * uy * tab[i][j + 1] + ux * uy * tab[i + 1][j + 1])


BP = [-1.0, 0.0, 0.7, 2.0]
TAB = [0.3, -1.2, 2.5, 2.45]


# ===================================================================== 1-D
def test_lookup1d_float_matches_numpy_interp_with_clamping():
    r = run(Lookup1D(BP, TAB), {"u": sweep(-3, 3)}, 1.0)
    np.testing.assert_allclose(r["y"], np.interp(r["u"], BP, TAB), rtol=0, atol=1e-12)
    assert r["y"][0] == 0.3 and r["y"][-1] == 2.45  # clamped at both ends


def test_lookup1d_float_mode_in_component_is_ideal():
    r = run(Lookup1D(BP, TAB, table_type="sfix16_En10"), {"u": sweep(-3, 3)}, 1.0, "float",
                {"u": "sfix16_En8"})
    np.testing.assert_allclose(r["y"], np.interp(r["u"], BP, TAB), rtol=0, atol=1e-12)


@pytest.mark.parametrize("dtype,rnd", [(None, "floor"), ("sfix8_En2", "nearest"), ("sfix16_En12", "ceiling")])
def test_lookup1d_fixed_is_exact_and_rounded_once(dtype, rnd):
    blk = Lookup1D(BP, TAB, table_type="sfix16_En10", dtype=dtype, rnd=rnd)
    r = run(blk, {"u": sweep(-3, 3)}, 1.0, "fixed", {"u": "sfix16_En8"})
    bp = [q_nearest(v, "sfix16_En8") for v in BP]      # default breakpoint type: the input's
    tab = [q_nearest(v, "sfix16_En10") for v in TAB]
    out = dtype or "sfix16_En10"                        # default output: the table type
    expected = [out_q(interp1(u, bp, tab), out, rnd) for u in exact(r, "u")]
    assert exact(r, "y") == expected
    assert r.types["y"].name == out


def test_lookup1d_defaults_to_input_type_everywhere():
    r = run(Lookup1D([0, 1, 2], [0.0, 0.5, 3.0]), {"u": sweep(-1, 3)}, 1.0, "fixed", {"u": "sfix8_En3"})
    assert r.types["y"].name == "sfix8_En3"
    expected = [out_q(interp1(u, [0, 1, 2], [0, Fraction(1, 2), 3]), "sfix8_En3", "floor") for u in exact(r, "u")]
    assert exact(r, "y") == expected


def test_lookup1d_output_saturates():
    blk = Lookup1D([0.0, 1.0], [0.0, 10.0], table_type="sfix16_En8", dtype="sfix8_En4")
    r = run(blk, {"u": sweep(0, 1)}, 1.0, "fixed", {"u": "ufix16_En12"})
    expected = [min(out_q(10 * u, "sfix8_En4", "floor"), Fraction(127, 16)) for u in exact(r, "u")]
    assert exact(r, "y") == expected
    assert exact(r, "y")[-1] == Fraction(127, 16)


def test_lookup1d_explicit_breakpoint_type():
    blk = Lookup1D([0.1, 0.35, 0.9], [1, 2, 0], bp_type="ufix8_En3", table_type="sfix8_En4")
    r = run(blk, {"u": sweep(0, 1)}, 1.0, "fixed", {"u": "ufix16_En14"})
    bp = [q_nearest(v, "ufix8_En3") for v in (0.1, 0.35, 0.9)]
    assert bp == [Fraction(1, 8), Fraction(3, 8), Fraction(7, 8)]
    tab = [Fraction(1), Fraction(2), Fraction(0)]
    assert exact(r, "y") == [out_q(interp1(u, bp, tab), "sfix8_En4", "floor") for u in exact(r, "u")]


@pytest.mark.parametrize("kwargs,match", [
    (dict(breakpoints=[0, 1, 1], table=[0, 1, 2]), "strictly increasing"),
    (dict(breakpoints=[0, 2, 1], table=[0, 1, 2]), "strictly increasing"),
    (dict(breakpoints=[0], table=[0]), "at least 2"),
    (dict(breakpoints=[0, 1], table=[0, 1, 2]), "2 breakpoints but 3 table values"),
    (dict(breakpoints=[0, 1], table=[0, 300], table_type="int8"), "300"),
    (dict(breakpoints=[0, 0.01, 1], table=[0, 1, 2], bp_type="sfix8_En2"), "strictly increasing once quantized"),
    (dict(breakpoints=[0, 1], table=[0, 1], rnd="up"), "rounding"),
])
def test_lookup1d_validation(kwargs, match):
    with pytest.raises(ParameterError, match=f"m/blk.*{match}"):
        run(Lookup1D(**kwargs), {"u": sweep(0, 1)}, 0.1)


def test_lookup1d_breakpoints_collapse_in_default_input_type():
    blk = Lookup1D([0.0, 0.2, 1.0], [0, 1, 2])
    with pytest.raises(ParameterError, match="m/c/blk.*once quantized to int8"):
        run(blk, {"u": sweep(0, 1)}, 0.1, "fixed", {"u": "int8"})


def test_lookup1d_table_value_out_of_default_output_type():
    blk = Lookup1D([0.0, 1.0], [0, 1000])
    with pytest.raises(ParameterError, match="m/c/blk.*1000"):
        run(blk, {"u": sweep(0, 1)}, 0.1, "fixed", {"u": "sfix16_En8"})


# ===================================================================== 2-D
BX = [0.0, 1.0, 2.5]
BY = [-1.0, 0.0, 1.0, 3.0]
TAB2 = [[0.0, 1.0, 2.0, -1.0],
        [0.5, 1.5, -2.0, 3.0],
        [2.0, 0.25, 1.0, 1.0]]


def test_lookup2d_float_bilinear():
    feeds = {"u1": sweep(-0.5, 3.0), "u2": PiecewiseLinear([0, 0.5, 1], [-2, 3.5, 0.2])}
    r = run(Lookup2D(BX, BY, TAB2), feeds, 1.0)
    expected = [interp2(Fraction(x), Fraction(y), [Fraction(v) for v in BX], [Fraction(v) for v in BY],
                        [[Fraction(v) for v in row] for row in TAB2]) for x, y in zip(r["u1"], r["u2"])]
    np.testing.assert_allclose(r["y"], [float(e) for e in expected], rtol=0, atol=1e-12)


@pytest.mark.parametrize("rnd", ["floor", "nearest"])
def test_lookup2d_fixed_exact(rnd):
    feeds = {"u1": sweep(-0.5, 3.0), "u2": PiecewiseLinear([0, 0.5, 1], [-2, 3.5, 0.2])}
    types = {"u1": "ufix16_En12", "u2": "sfix16_En9"}
    blk = Lookup2D(BX, BY, TAB2, table_type="sfix16_En7", dtype="sfix16_En10", rnd=rnd)
    r = run(blk, feeds, 1.0, "fixed", types)
    bx = [q_nearest(v, "ufix16_En12") for v in BX]
    by = [q_nearest(v, "sfix16_En9") for v in BY]
    tab = [[q_nearest(v, "sfix16_En7") for v in row] for row in TAB2]
    expected = [out_q(interp2(x, y, bx, by, tab), "sfix16_En10", rnd)
                for x, y in zip(exact(r, "u1"), exact(r, "u2"))]
    assert exact(r, "y") == expected
    assert exact(r, "u1")[0] == 0  # u1 = -0.5 saturated at the unsigned inport: clamped corner


def test_lookup2d_default_types():
    blk = Lookup2D([0, 1], [0, 2], [[0, 1], [2, 4]])
    r = run(blk, {"u1": sweep(0, 1), "u2": Constant(1.0)}, 1.0, "fixed", {"u1": "sfix8_En4", "u2": "int8"})
    assert r.types["y"].name == "sfix8_En4"
    # at u2 = 1 the column blend is (t_i0 + t_i1) / 2: 0.5 at x = 0 and 3 at x = 1
    expected = [out_q(Fraction(1, 2) + x * Fraction(5, 2), "sfix8_En4", "floor") for x in exact(r, "u1")]
    assert exact(r, "y") == expected


@pytest.mark.parametrize("kwargs,match", [
    (dict(bpx=[0, 0], bpy=[0, 1], table=[[0, 1], [1, 2]]), "bpx must be strictly increasing"),
    (dict(bpx=[0, 1], bpy=[1, 0], table=[[0, 1], [1, 2]]), "bpy must be strictly increasing"),
    (dict(bpx=[0, 1, 2], bpy=[0, 1], table=[[0, 1], [1, 2]]), "3 rows"),
    (dict(bpx=[0, 1], bpy=[0, 1], table=[[0, 1], [1, 2, 3]]), "2 values"),
    (dict(bpx=[0, 1], bpy=[0, 1], table=[[0, 1], [1, 500]], table_type="int8"), "500"),
])
def test_lookup2d_validation(kwargs, match):
    with pytest.raises(ParameterError, match=f"m/blk.*{match}"):
        run(Lookup2D(**kwargs), {"u1": sweep(0, 1), "u2": sweep(0, 1)}, 0.1)
