"""Lookup-table blocks: 1-D and 2-D linear interpolation with end clamping.

The semantics are the IR's ``lookup1d`` / ``lookup2d`` (``mbd.fixpt.interpolator1d`` /
``interpolator2d``, spec rule R14): breakpoints and table values are quantized offline to their
types (nearest, saturating; they must be in range, and breakpoints must stay strictly increasing
once quantized), the input is clamped to the breakpoint range, and the interpolated value is
computed **exactly** as a rational number from the stored values and rounded **once** to the
output type with ``rnd`` (default floor), saturated. If any type involved is floating point the
same formula is evaluated in double and then converted. Inside a component in float mode every
type is double and every value keeps its ideal value.

Types default as Simulink's: breakpoints in the type of their input, table values in the output
type; the output type is ``dtype`` if given, else ``table_type`` if given, else the input type
(``u1``'s for 2-D).
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from mbd.block import Block, CheckContext, Checked, Port, SampleTimeLike
from mbd.blocks._common import (block_type, check_increasing, check_modes, check_quantized_increasing,
                                declared_in_type, fail, real_number, representable)
from mbd.types import DataType

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import Var


class Lookup1D(Block):
    """``y = interp(u)`` over the points ``(breakpoints[i], table[i])``.

    With ``u`` clamped to ``[b_0, b_{n-1}]`` and ``b_i <= u <= b_{i+1}``:
    ``y = t_i + (u - b_i) * (t_{i+1} - t_i) / (b_{i+1} - b_i)``, exact, rounded once with ``rnd``
    to the output type and saturated. Breakpoints: at least 2, strictly increasing, in
    ``bp_type`` (default: the input type); table: the same length, in ``table_type`` (default:
    the output type)."""

    def __init__(self, breakpoints: Iterable[float], table: Iterable[float], bp_type: "DataType | str | None" = None,
                 table_type: "DataType | str | None" = None, dtype: "DataType | str | None" = None,
                 rnd: str = "floor", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.breakpoints, self.table = list(breakpoints), list(table)
        self.bp_type = block_type(self.path, "bp_type", bp_type)
        self.table_type = block_type(self.path, "table_type", table_type)
        self.dtype = block_type(self.path, "dtype", dtype)
        self.rnd = rnd
        self.inputs = [Port("u")]
        self.outputs = [Port("y", self.dtype or self.table_type)]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd)
        breakpoints = tuple(real_number(self, "breakpoint", v) for v in self.breakpoints)
        table = tuple(real_number(self, "table value", v) for v in self.table)
        check_increasing(self, "breakpoints", breakpoints)
        if len(table) != len(breakpoints):
            raise fail(self, f"{len(breakpoints)} breakpoints but {len(table)} table values")
        if self.bp_type is not None:
            check_quantized_increasing(self, "breakpoint", breakpoints, self.bp_type)
        if self.table_type is not None:
            for v in table:
                representable(self.path, "table value", v, self.table_type)
        return Checked({"breakpoints": breakpoints, "table": table})

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        breakpoints, table = b.structural("breakpoints"), b.structural("table")
        bpt = self.bp_type or declared_in_type(b, "u")
        tt = self.table_type or b.declared_out_type("y")
        check_quantized_increasing(self, "breakpoint", breakpoints, bpt)
        for v in table:
            representable(self.path, "table value", v, tt)
        return {"y": b.lookup1d(u["u"], breakpoints, table, bpt, tt, b.out_type("y"), self.rnd)}


class Lookup2D(Block):
    """``y = interp2(u1, u2)``, bilinear, over the grid ``bpx x bpy`` with ``table[i][j]`` the value
    at ``(bpx[i], bpy[j])`` (rows follow ``bpx``, the breakpoints of ``u1``; columns ``bpy``, those
    of ``u2``).

    Both inputs are clamped to their breakpoint ranges; with ``ex = u1 - bx_i``, ``dx = bx_{i+1} -
    bx_i`` and ``ey``, ``dy`` likewise the exact result
    ``[(dx-ex)(dy-ey) t_ij + ex(dy-ey) t_{i+1,j} + (dx-ex) ey t_{i,j+1} + ex ey t_{i+1,j+1}] / (dx dy)``
    is rounded once with ``rnd`` to the output type and saturated. ``bpx_type`` / ``bpy_type``
    default to the types of ``u1`` / ``u2``, ``table_type`` to the output type."""

    def __init__(self, bpx: Iterable[float], bpy: Iterable[float], table: Iterable[Iterable[float]], bpx_type: "DataType | str | None" = None,
                 bpy_type: "DataType | str | None" = None, table_type: "DataType | str | None" = None,
                 dtype: "DataType | str | None" = None, rnd: str = "floor", name: str | None = None,
                 sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.bpx, self.bpy = list(bpx), list(bpy)
        try:
            self.table = [list(row) for row in table]
        except TypeError:
            raise fail(self, "table must be a sequence of rows (one per bpx breakpoint)") from None
        self.bpx_type = block_type(self.path, "bpx_type", bpx_type)
        self.bpy_type = block_type(self.path, "bpy_type", bpy_type)
        self.table_type = block_type(self.path, "table_type", table_type)
        self.dtype = block_type(self.path, "dtype", dtype)
        self.rnd = rnd
        self.inputs = [Port("u1"), Port("u2")]
        self.outputs = [Port("y", self.dtype or self.table_type)]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd)
        bpx = tuple(real_number(self, "bpx breakpoint", v) for v in self.bpx)
        bpy = tuple(real_number(self, "bpy breakpoint", v) for v in self.bpy)
        check_increasing(self, "bpx", bpx)
        check_increasing(self, "bpy", bpy)
        if len(self.table) != len(bpx) or any(len(row) != len(bpy) for row in self.table):
            shape = f"{len(self.table)} rows of lengths {sorted({len(r) for r in self.table})}"
            raise fail(self, f"table must have {len(bpx)} rows (one per bpx) of {len(bpy)} "
                       f"values (one per bpy); got {shape}")
        table = tuple(tuple(real_number(self, "table value", v) for v in row) for row in self.table)
        if self.bpx_type is not None:
            check_quantized_increasing(self, "bpx breakpoint", bpx, self.bpx_type)
        if self.bpy_type is not None:
            check_quantized_increasing(self, "bpy breakpoint", bpy, self.bpy_type)
        if self.table_type is not None:
            for row in table:
                for v in row:
                    representable(self.path, "table value", v, self.table_type)
        return Checked({"bpx": bpx, "bpy": bpy, "table": table})

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        bpx, bpy = b.structural("bpx"), b.structural("bpy")
        table: Sequence[Sequence[float]] = b.structural("table")
        bxt = self.bpx_type or declared_in_type(b, "u1")
        byt = self.bpy_type or declared_in_type(b, "u2")
        tt = self.table_type or b.declared_out_type("y")
        check_quantized_increasing(self, "bpx breakpoint", bpx, bxt)
        check_quantized_increasing(self, "bpy breakpoint", bpy, byt)
        for row in table:
            for v in row:
                representable(self.path, "table value", v, tt)
        return {"y": b.lookup2d(u["u1"], u["u2"], bpx, bpy, table, bxt, byt, tt,
                                b.out_type("y"), self.rnd)}


__all__ = ["Lookup1D", "Lookup2D"]
