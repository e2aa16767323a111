"""Logic blocks: relational and logical operators, compare-to-constant, switch.

Comparisons are on the **exact real values** of their operands (the IR's ``cmp``: fixed-point
operands are aligned to a common binary point, a float operand compares in double, NaN is unequal
to everything). Logical inputs are true when nonzero. Boolean outputs are of type ``boolean``.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from mbd.block import Block, CheckContext, Checked, Port, SampleTimeLike
from mbd.blocks._common import (block_type, check_modes, compare_to_real, fail, normalize_op,
                                real_number)
from mbd.fixpt import Comparison
from mbd.types import BOOLEAN, DataType

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import Var


class RelationalOperator(Block):
    """``y = u1 <op> u2`` (boolean) for ``op`` in ``== != < <= > >=`` (``~=`` is accepted for
    ``!=``), exact across binary points: ``sfix8_En1`` 1.5 equals ``sfix16_En8`` 1.5."""

    def __init__(self, op: str = "==", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.op = normalize_op(self, op)
        self.inputs = [Port("u1"), Port("u2")]
        self.outputs = [Port("y", BOOLEAN)]

    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        return {"y": BOOLEAN}

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {"y": b.cmp(self.op, u["u1"], u["u2"])}


_LOGICAL_OPS = ("AND", "OR", "NAND", "NOR", "XOR", "NOT")


class LogicalOperator(Block):
    """Boolean logic over ``n`` inputs ``u1..un``, output ``boolean``. An input is true iff its real
    value is nonzero (a NaN is unequal to 0, so it is true):

    * ``AND``: all true; ``OR``: any true; ``NAND = not AND``; ``NOR = not OR``;
    * ``XOR``: an odd number of inputs true (for two inputs: exactly one);
    * ``NOT``: one input, named ``u``: ``y = not u``.

    ``n`` defaults to 2 (1 for ``NOT``, which takes exactly one input). Every input is evaluated
    (no short circuit)."""

    def __init__(self, op: str = "AND", n: int | None = None, name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        key = op.upper() if isinstance(op, str) else op
        if key not in _LOGICAL_OPS:
            raise fail(self, f"unknown logical operator {op!r}; expected one of {', '.join(_LOGICAL_OPS)}")
        if n is None:
            n = 1 if key == "NOT" else 2
        if key == "NOT" and n != 1:
            raise fail(self, f"NOT takes exactly one input, got n={n!r}")
        if key != "NOT" and (not isinstance(n, int) or n < 2):
            raise fail(self, f"{key} needs n >= 2 inputs, got {n!r}")
        self.op, self.n = key, n
        self.inputs = [Port("u")] if key == "NOT" else [Port(f"u{i + 1}") for i in range(n)]
        self.outputs = [Port("y", BOOLEAN)]

    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        return {"y": BOOLEAN}

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        if self.op == "NOT":
            return {"y": b.not_(u["u"])}
        xs = [u[f"u{i + 1}"] for i in range(self.n)]
        combine = {"AND": b.and_, "NAND": b.and_, "OR": b.or_, "NOR": b.or_, "XOR": b.xor}[self.op]
        acc = combine(xs[0], xs[1])
        for x in xs[2:]:
            acc = combine(acc, x)
        if self.op in ("NAND", "NOR"):
            acc = b.not_(acc)
        return {"y": acc}


class CompareToConstant(Block):
    """``y = u <op> constant`` (boolean), on the exact real values of ``u`` and of ``constant``
    (the constant is never rounded in a way that changes the answer: for a fixed-point ``u`` it is
    placed on ``u``'s grid with the rounding direction that keeps the comparison exact, and a
    constant outside ``u``'s range gives the constant answer)."""

    def __init__(self, op: str, constant: float, name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.op = normalize_op(self, op)
        self.constant = constant
        self.inputs = [Port("u")]
        self.outputs = [Port("y", BOOLEAN)]

    def check(self, ctx: CheckContext) -> Checked:
        return Checked({"constant": real_number(self, "constant", self.constant)})

    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        return {"y": BOOLEAN}

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {"y": compare_to_real(b, self.op, u["u"], b.structural("constant"))}


_CRITERIA = {">=": Comparison.GE, ">": Comparison.GT, "!=0": Comparison.NE, "~=0": Comparison.NE}


class Switch(Block):
    """Simulink's Switch: ``y = u1`` if the control input ``u2`` passes the criterion, else ``u3``.

    ``criterion``: ``">="`` (``u2 >= threshold``), ``">"`` (``u2 > threshold``) or ``"!=0"``
    (``u2 != 0``; ``threshold`` unused), compared exactly on real values (as
    :class:`CompareToConstant`). Both data inputs are converted to the output type ``dtype``
    (default: ``u1``'s type) with ``rnd``/``ovf`` and only then selected; both are always computed
    (no lazy evaluation). Stateless, direct feedthrough from all three inputs."""

    def __init__(self, threshold: float = 0.0, criterion: str = ">=", dtype: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        if criterion not in _CRITERIA:
            raise fail(self, f"unknown switch criterion {criterion!r}; expected '>=', '>' or '!=0'")
        self.threshold, self.criterion = threshold, criterion
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port("u1"), Port("u2"), Port("u3")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        return Checked({"threshold": real_number(self, "threshold", self.threshold)})

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        t = b.out_type("y")
        op = _CRITERIA[self.criterion]
        value = 0.0 if op == Comparison.NE else b.structural("threshold")
        cond = compare_to_real(b, op, u["u2"], value, hint="pass")
        a = b.convert(u["u1"], t, self.rnd, self.ovf)
        c = b.convert(u["u3"], t, self.rnd, self.ovf)
        return {"y": b.select(cond, a, c)}


__all__ = ["RelationalOperator", "LogicalOperator", "CompareToConstant", "Switch"]
