"""Assessment expressions: a small whitelisted grammar over logged signals, parsed, never ``eval``'d.

``parse_expression("always(abs(v - v_ref) < 1, 0, 5)")`` reads the text with ``ast.parse(mode="eval")``
and walks the Python syntax tree against a whitelist, building this module's own node tree. Nothing
in the text is ever executed or looked up: a name is a signal name, and the only calls are the
five built into the grammar. The exact grammar and semantics are in ``docs/assessments.md``:

* numbers and signal names; unary ``-``/``+``; binary ``+ - * /``; ``abs(x)``, ``min(a, b, ...)``,
  ``max(a, b, ...)`` (elementwise) -- these are *numeric*;
* comparisons ``< <= > >= == !=`` of numbers (chains ``0 <= u <= 1`` mean ``0 <= u and u <= 1``),
  ``True``/``False``, ``and``/``or``/``not`` of predicates, and the bounded future operators
  ``always(phi, a, b)`` / ``eventually(phi, a, b)`` (phi holds at every / some sample with time in
  ``[t + a, t + b]``, ``0 <= a <= b`` number literals in seconds) -- these are *predicates*.

A predicate has two semantics, both vectorized over the samples: :meth:`Expr.value` (boolean) and
:meth:`Expr.robustness` (the quantitative semantics of STL: how far from flipping, in the signal's
units; positive where true, negative where false). Windows that run past the end of the trace use
the samples that exist, as rtamt's discrete-time offline monitor does.
"""
from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping

import numpy as np

from mbd.errors import AssessmentError, ExpressionError
from mbd.fixpt import Comparison
from mbd.units import DIMENSIONLESS, Unit, UnitError, parse_unit

__all__ = ["Expr", "parse_expression", "UnitMismatch", "unit_mismatches", "quantity_unit", "unit_text", "always", "eventually", "sample_period", "window_samples",
           "MAX_LENGTH", "MAX_DEPTH", "UNIFORM_TOLERANCE"]

#: The largest temporal bound accepted [s] (11.6 days): a bound is a window over a simulated
#: scenario, and a larger one would only overflow the sample arithmetic.
MAX_BOUND = 1e6
#: The longest expression text accepted; requirements are one-liners, and it bounds the parser's work.
MAX_LENGTH = 10_000
#: The deepest syntax tree accepted, in nodes from the root to a leaf (``x < 1`` is 3 deep; every
#: operator, call or parenthesized operand adds one; ``a + b + c`` is a chain of two additions).
#: The tree is built and evaluated by recursion, a Python frame or two per level: the bound keeps
#: every walk far below Python's recursion limit, wherever it is called from. It is checked by an
#: iterative walk before anything recursive runs.
MAX_DEPTH = 100
#: Sample times are uniform if every step is within this fraction of the mean step. Simulation
#: times are exact multiples of the base tick, so this only has to absorb float rounding.
UNIFORM_TOLERANCE = 1e-6
# A window bound that is a multiple of the sampling period up to float rounding includes that sample.
_BOUND_EPS = 1e-9

_FUNCTIONS = ("abs", "min", "max")
_TEMPORAL = ("always", "eventually")

# Python's precedence levels, for printing the normalized text with as few parentheses as needed.
_P_OR, _P_AND, _P_NOT, _P_CMP, _P_ADD, _P_MUL, _P_UNARY, _P_ATOM = range(1, 9)


# ---------------------------------------------------------------------------------------------
# the trace an expression is evaluated on


def sample_period(t: np.ndarray) -> float:
    """The sampling period of a uniformly sampled, increasing time vector ``t`` [s].

    Raises :class:`AssessmentError` if ``t`` has fewer than two samples, does not increase, or
    any step differs from the mean step by more than ``UNIFORM_TOLERANCE`` of it."""
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise AssessmentError(f"a time window needs at least two samples, got {t.size}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not (math.isfinite(dt) and dt > 0):
        raise AssessmentError("a time window needs increasing, finite sample times")
    steps = np.diff(t)
    worst = float(np.max(np.abs(steps - dt)))
    if not worst <= UNIFORM_TOLERANCE * dt:
        i = int(np.argmax(np.abs(steps - dt)))
        raise AssessmentError(f"a time window needs uniformly sampled time: the step at t={t[i]:.6g} s is "
                              f"{steps[i]:.6g} s, the mean step {dt:.6g} s")
    return float(dt)


def window_samples(a: float, b: float, dt: float) -> tuple[int, int]:
    """The window ``[t + a, t + b]`` as sample offsets ``(na, nb)``: the samples ``i + na .. i + nb``
    are those whose time is in the window, for a uniform period ``dt``. An empty window is an error."""
    na = math.ceil(a / dt - _BOUND_EPS)
    nb = math.floor(b / dt + _BOUND_EPS)
    if nb < na:
        raise AssessmentError(f"the window [{a:g}, {b:g}] s holds no sample at the sampling period {dt:g} s")
    return na, nb


def _forward_window(x: np.ndarray, na: int, nb: int, reduce: str) -> np.ndarray:
    """``out[i] = min`` (or ``max``, ``all``, ``any``) of ``x[i + na .. i + nb]``, where the window is
    cut at the end of ``x``; a window that starts past the end gives the operator's identity
    (+inf / -inf / True / False). This is rtamt's discrete-time offline rule."""
    # scipy is imported on first use, not with the module: it costs about half a second, and
    # loading a requirement file parses its expressions but never evaluates one
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    n = x.size
    filt: Callable = minimum_filter1d if reduce in ("min", "all") else maximum_filter1d
    if reduce in ("all", "any"):
        data, fill = x.astype(np.uint8), (1 if reduce == "all" else 0)
    else:
        data, fill = x.astype(np.float64), (np.inf if reduce == "min" else -np.inf)
    out = np.full(n, fill, dtype=data.dtype)
    if na < n:
        # Past the end the filter pads with the identity, which is exactly the truncated window; a
        # window longer than the trace covers the same samples as one of the trace's length.
        size = min(nb - na + 1, n)
        # origin -(size // 2) makes the filter look forward: m[j] = reduce(x[j .. j + size - 1]).
        m = filt(data, size=size, mode="constant", cval=fill, origin=-(size // 2))
        out[:n - na] = m[na:]
    return out.astype(bool) if reduce in ("all", "any") else out


@dataclass
class _Trace:
    """The signals and time of one evaluation; the sampling period is found only if needed."""

    env: Mapping[str, Any]
    t: np.ndarray
    _dt: float | None = None
    _signals: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.t.size

    def signal(self, name: str) -> np.ndarray:
        if name not in self._signals:
            if name not in self.env:
                have = ", ".join(sorted(map(str, self.env))) if isinstance(self.env, Mapping) else ""
                raise AssessmentError(f"signal {name!r} is not in the trace" + (f"; it has {have}" if have else ""))
            x = np.asarray(self.env[name], dtype=np.float64)
            if x.shape != self.t.shape:
                raise AssessmentError(f"signal {name!r} has shape {x.shape}, the time vector {self.t.shape}")
            self._signals[name] = x
        return self._signals[name]

    def window(self, a: float, b: float) -> tuple[int, int]:
        if self._dt is None:
            self._dt = sample_period(self.t)
        return window_samples(a, b, self._dt)

    def full(self, x: Any) -> np.ndarray:
        """A constant subexpression broadcast to one value per sample."""
        return np.broadcast_to(x, self.t.shape)


# ---------------------------------------------------------------------------------------------
# the node tree


class _Node:
    """A node of the expression tree. ``value`` and ``rob`` may return a scalar for a constant
    subtree; :class:`Expr` broadcasts at the top."""

    predicate: ClassVar[bool] = False
    prec: ClassVar[int] = _P_ATOM

    def names(self) -> frozenset[str]:
        return frozenset().union(*(c.names() for c in self.children()))

    def horizon(self) -> float:
        return max((c.horizon() for c in self.children()), default=0.0)

    def children(self) -> tuple["_Node", ...]:
        return ()

    def text(self) -> str:
        raise NotImplementedError

    def value(self, tr: _Trace) -> Any:
        raise NotImplementedError

    def rob(self, tr: _Trace) -> Any:
        # The robustness of a numeric node is its value: comparisons are built on differences.
        return self.value(tr)

    def wrap(self, prec: int) -> str:
        s = self.text()
        return f"({s})" if self.prec < prec else s


@dataclass(frozen=True)
class _Number(_Node):
    number: float
    literal: str

    def text(self) -> str:
        return self.literal

    def value(self, tr: _Trace) -> Any:
        return np.float64(self.number)


@dataclass(frozen=True)
class _Boolean(_Node):
    truth: bool
    predicate: ClassVar[bool] = True

    def text(self) -> str:
        return repr(self.truth)

    def value(self, tr: _Trace) -> Any:
        return np.bool_(self.truth)

    def rob(self, tr: _Trace) -> Any:
        return np.float64(np.inf if self.truth else -np.inf)


@dataclass(frozen=True)
class _Signal(_Node):
    name: str

    def names(self) -> frozenset[str]:
        return frozenset((self.name,))

    def text(self) -> str:
        return self.name

    def value(self, tr: _Trace) -> Any:
        return tr.signal(self.name)


@dataclass(frozen=True)
class _Negate(_Node):
    operand: _Node
    prec: ClassVar[int] = _P_UNARY

    def children(self):
        return (self.operand,)

    def text(self) -> str:
        return "-" + self.operand.wrap(_P_UNARY)

    def value(self, tr: _Trace) -> Any:
        return -self.operand.value(tr)


_ARITH: dict[str, tuple[int, Callable]] = {
    "+": (_P_ADD, np.add), "-": (_P_ADD, np.subtract), "*": (_P_MUL, np.multiply), "/": (_P_MUL, np.divide)}


@dataclass(frozen=True)
class _Arith(_Node):
    op: str
    left: _Node
    right: _Node

    @property
    def prec(self) -> int:  # type: ignore[override]
        return _ARITH[self.op][0]

    def children(self):
        return (self.left, self.right)

    def text(self) -> str:
        p = self.prec
        # The right operand is parenthesized at equal precedence: a - (b - c) is not (a - b) - c.
        return f"{self.left.wrap(p)} {self.op} {self.right.wrap(p + 1)}"

    def value(self, tr: _Trace) -> Any:
        # Division by zero gives inf/nan as IEEE says; a comparison on nan is then false (see _Compare).
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return _ARITH[self.op][1](self.left.value(tr), self.right.value(tr))


@dataclass(frozen=True)
class _Call(_Node):
    """abs(x), min(a, b, ...), max(a, b, ...): elementwise, numeric."""

    function: str
    args: tuple[_Node, ...]

    def children(self):
        return self.args

    def text(self) -> str:
        return f"{self.function}({', '.join(a.text() for a in self.args)})"

    def value(self, tr: _Trace) -> Any:
        vals = [a.value(tr) for a in self.args]
        if self.function == "abs":
            return np.abs(vals[0])
        reduce = np.minimum if self.function == "min" else np.maximum
        out = vals[0]
        for v in vals[1:]:
            out = reduce(out, v)
        return out


_COMPARE: dict[Comparison, Callable | None] = {
    Comparison.LT: np.less, Comparison.LE: np.less_equal, Comparison.GT: np.greater, Comparison.GE: np.greater_equal,
    Comparison.EQ: np.equal, Comparison.NE: None}


@dataclass(frozen=True)
class _Compare(_Node):
    op: str
    left: _Node
    right: _Node
    predicate: ClassVar[bool] = True
    prec: ClassVar[int] = _P_CMP

    def children(self):
        return (self.left, self.right)

    def text(self) -> str:
        return f"{self.left.wrap(_P_ADD)} {self.op} {self.right.wrap(_P_ADD)}"

    def value(self, tr: _Trace) -> Any:
        a, b = self.left.value(tr), self.right.value(tr)
        if self.op == "!=":
            # Not numpy's !=, which is true for nan: every comparison with a nan operand is false,
            # in agreement with its robustness of -inf.
            return np.less(a, b) | np.greater(a, b)
        return _COMPARE[self.op](a, b)

    def rob(self, tr: _Trace) -> Any:
        a, b = self.left.value(tr), self.right.value(tr)
        with np.errstate(invalid="ignore", over="ignore"):
            if self.op in ("<", "<="):
                r = np.subtract(b, a)
            elif self.op in (">", ">="):
                r = np.subtract(a, b)
            elif self.op == "==":
                r = -np.abs(np.subtract(a, b))
            else:
                r = np.abs(np.subtract(a, b))
        # A nan operand (a diverged simulation) counts as violated by an unbounded amount; inf - inf
        # of two equal infinities is the boundary, 0, so that the sign still agrees with the value.
        return np.where(np.isnan(r), np.where(np.equal(a, b), 0.0, -np.inf), r)


@dataclass(frozen=True)
class _Not(_Node):
    operand: _Node
    predicate: ClassVar[bool] = True
    prec: ClassVar[int] = _P_NOT

    def children(self):
        return (self.operand,)

    def text(self) -> str:
        return "not " + self.operand.wrap(_P_NOT)

    def value(self, tr: _Trace) -> Any:
        return np.logical_not(self.operand.value(tr))

    def rob(self, tr: _Trace) -> Any:
        return -self.operand.rob(tr)


@dataclass(frozen=True)
class _Junction(_Node):
    """``and`` (conjunction=True) or ``or`` of two or more predicates."""

    conjunction: bool
    operands: tuple[_Node, ...]
    predicate: ClassVar[bool] = True

    @property
    def prec(self) -> int:  # type: ignore[override]
        return _P_AND if self.conjunction else _P_OR

    def children(self):
        return self.operands

    def text(self) -> str:
        word = " and " if self.conjunction else " or "
        return word.join(o.wrap(self.prec + 1) for o in self.operands)

    def value(self, tr: _Trace) -> Any:
        combine = np.logical_and if self.conjunction else np.logical_or
        out = self.operands[0].value(tr)
        for o in self.operands[1:]:
            out = combine(out, o.value(tr))
        return out

    def rob(self, tr: _Trace) -> Any:
        combine = np.minimum if self.conjunction else np.maximum
        out = self.operands[0].rob(tr)
        for o in self.operands[1:]:
            out = combine(out, o.rob(tr))
        return out


@dataclass(frozen=True)
class _Temporal(_Node):
    """always(phi, a, b) / eventually(phi, a, b) over the samples with time in [t + a, t + b]."""

    op: str
    phi: _Node
    a: float
    b: float
    a_literal: str
    b_literal: str
    predicate: ClassVar[bool] = True

    def children(self):
        return (self.phi,)

    def horizon(self) -> float:
        return self.b + self.phi.horizon()

    def text(self) -> str:
        return f"{self.op}({self.phi.text()}, {self.a_literal}, {self.b_literal})"

    def value(self, tr: _Trace) -> Any:
        na, nb = tr.window(self.a, self.b)
        inner = tr.full(self.phi.value(tr))
        return _forward_window(inner, na, nb, "all" if self.op == "always" else "any")

    def rob(self, tr: _Trace) -> Any:
        na, nb = tr.window(self.a, self.b)
        inner = tr.full(self.phi.rob(tr))
        return _forward_window(inner, na, nb, "min" if self.op == "always" else "max")


# ---------------------------------------------------------------------------------------------
# the public expression


@dataclass(frozen=True)
class Expr:
    """A parsed assessment expression. Two expressions are equal if their normalized trees are.

    ``text`` is the source as written; ``str(expr)`` the normalized text (one space around binary
    operators, minimal parentheses, comparison chains spelled out with ``and``), which parses back
    to an equal expression."""

    text: str = field(compare=False)
    root: _Node = field(repr=False)

    @property
    def names(self) -> frozenset[str]:
        """The signal names the expression reads."""
        return self.root.names()

    @property
    def is_predicate(self) -> bool:
        """True for a condition (comparison, and/or/not, always/eventually), False for a number."""
        return self.root.predicate

    @property
    def horizon(self) -> float:
        """How many seconds of future the value at t looks at: the sum of the upper bounds of nested
        always/eventually (the largest over the branches), 0 without them."""
        return float(self.root.horizon())

    def __str__(self) -> str:
        return self.root.text()

    def bounded_quantity(self) -> "tuple[Expr, str, float] | None":
        """For one comparison with a number on one side (``abs(v - v_ref) < 1``, ``0.5 <= u``):
        the other side as an expression, ``"max"`` if the condition bounds it from above or
        ``"min"`` from below, and the number; None for anything else (a conjunction, ``==``)."""
        def number(node: _Node) -> float | None:   # a literal, or a negated one (-3)
            if isinstance(node, _Number):
                return node.number
            if isinstance(node, _Negate) and isinstance(node.operand, _Number):
                return -node.operand.number
            return None

        r = self.root
        if not isinstance(r, _Compare) or r.op in ("==", "!="):
            return None
        left, right = number(r.left), number(r.right)
        if right is not None and left is None:
            side, bound, upper = r.left, right, r.op in ("<", "<=")
        elif left is not None and right is None:
            side, bound, upper = r.right, left, r.op in (">", ">=")
        else:
            return None
        return Expr(side.text(), side), ("max" if upper else "min"), bound

    def ranged_quantity(self) -> "Expr | None":
        """For a range, a conjunction of one-sided comparisons of one quantity with numbers
        (``0 <= u <= 1``, ``u > -1 and u < 1``): that quantity; None for anything else."""
        r = self.root
        if not (isinstance(r, _Junction) and r.conjunction):
            return None
        sides = []
        for op in r.operands:
            form = Expr(op.text(), op).bounded_quantity()
            if form is None:
                return None
            sides.append(form[0])
        return sides[0] if all(s == sides[0] for s in sides) else None

    def unit_mismatches(self, units: Mapping[str, str | None]) -> "list[UnitMismatch]":
        """:func:`unit_mismatches` of this expression."""
        return unit_mismatches(self, units)

    def value(self, env: Mapping[str, Any], t: Any) -> np.ndarray:
        """The value at every sample of ``t``: float64 for a numeric expression, bool for a
        predicate (boolean semantics: ``always`` is "all" over the window, ``eventually`` "any").

        ``env`` maps signal names to arrays of the same length as ``t`` (a ``SimResult`` works).
        A missing signal raises :class:`AssessmentError`; so does a temporal operator on
        non-uniformly sampled time."""
        tr = _trace(env, t)
        v = tr.full(self.root.value(tr))
        return np.array(v, dtype=bool if self.is_predicate else np.float64)

    def robustness(self, env: Mapping[str, Any], t: Any) -> np.ndarray:
        """The STL robustness at every sample of ``t`` (float64), for a predicate: ``a < b`` and
        ``a <= b`` give ``b - a``; ``a > b``, ``a >= b`` give ``a - b``; ``a == b`` gives
        ``-|a - b|``, ``a != b`` gives ``|a - b|``; ``and``/``or``/``not`` give min/max/negation;
        ``always``/``eventually`` the min/max over the window (cut at the trace end; +inf/-inf
        where the window starts past it); True/False give +inf/-inf; a nan difference gives -inf.

        Positive robustness implies the value is True, negative implies False; zero is the
        boundary (``x < 1`` at ``x == 1`` is False with robustness 0)."""
        if not self.is_predicate:
            raise ExpressionError("robustness needs a predicate (a comparison), not a number", self.text)
        tr = _trace(env, t)
        return np.array(tr.full(self.root.rob(tr)), dtype=np.float64)


def _trace(env: Mapping[str, Any], t: Any) -> _Trace:
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1:
        raise AssessmentError(f"the time vector must be one-dimensional, got shape {t.shape}")
    return _Trace(env, t)


def _temporal(op: str, phi: Expr, a: float, b: float) -> Expr:
    if not isinstance(phi, Expr) or not phi.is_predicate:
        raise ExpressionError(f"{op}() needs a predicate", str(phi))
    bounds = []
    for x in (a, b):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0 <= x <= MAX_BOUND:
            raise ExpressionError(f"{op}() bounds must be finite non-negative numbers of seconds, got {x!r}",
                                  str(phi))
        bounds.append(x)
    if a > b:
        raise ExpressionError(f"{op}() needs a <= b, got [{a!r}, {b!r}]", str(phi))
    node = _Temporal(op, phi.root, float(a), float(b), repr(a), repr(b))
    return Expr(node.text(), node)


def always(phi: Expr, a: float, b: float) -> Expr:
    """The expression ``always(phi, a, b)``, built without text (e.g. by an assessment)."""
    return _temporal("always", phi, a, b)


def eventually(phi: Expr, a: float, b: float) -> Expr:
    """The expression ``eventually(phi, a, b)``, built without text."""
    return _temporal("eventually", phi, a, b)


# ---------------------------------------------------------------------------------------------
# the parser: a whitelist walk over Python's syntax tree

_REFUSED: dict[type, str] = {
    ast.Attribute: "attribute access", ast.Subscript: "subscripts", ast.Lambda: "lambda",
    ast.JoinedStr: "f-strings", ast.FormattedValue: "f-strings", ast.NamedExpr: "assignment (:=)",
    ast.IfExp: "conditional expressions", ast.ListComp: "comprehensions", ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions", ast.GeneratorExp: "comprehensions", ast.List: "lists",
    ast.Tuple: "tuples", ast.Set: "sets", ast.Dict: "dicts", ast.Starred: "starred arguments",
    ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "slices",
}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_REFUSED_BINOPS = {ast.Pow: "**", ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.LShift: "<<",
                   ast.RShift: ">>", ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^"}
_CMPOPS = {ast.Lt: Comparison.LT, ast.LtE: Comparison.LE, ast.Gt: Comparison.GT, ast.GtE: Comparison.GE,
           ast.Eq: Comparison.EQ, ast.NotEq: Comparison.NE}


class _Parser:
    def __init__(self, text: str):
        self.source = text

    def fail(self, message: str, node: ast.AST | None) -> ExpressionError:
        col = getattr(node, "col_offset", None)
        return ExpressionError(message, self.source, col + 1 if col is not None else None)

    def numeric(self, node: ast.AST, what: str) -> _Node:
        out = self.walk(node)
        if out.predicate:
            raise self.fail(f"{what} needs a number, but {ast.unparse(node)!r} is a condition", node)
        return out

    def condition(self, node: ast.AST, what: str) -> _Node:
        out = self.walk(node)
        if not out.predicate:
            raise self.fail(f"{what} needs a condition, but {ast.unparse(node)!r} is a number", node)
        return out

    def walk(self, node: ast.AST) -> _Node:
        if isinstance(node, ast.Constant):
            return self.constant(node)
        if isinstance(node, ast.Name):
            if node.id.startswith("_"):
                raise self.fail(f"names beginning with '_' are not allowed ({node.id!r})", node)
            if node.id in _FUNCTIONS + _TEMPORAL:
                raise self.fail(f"{node.id!r} is a function of the grammar, not a signal", node)
            return _Signal(node.id)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Not):
                return _Not(self.condition(node.operand, "'not'"))
            if isinstance(node.op, (ast.USub, ast.UAdd)):
                operand = self.numeric(node.operand, "a sign")
                return _Negate(operand) if isinstance(node.op, ast.USub) else operand
            raise self.fail("'~' is not allowed", node)
        if isinstance(node, ast.BinOp):
            op = _BINOPS.get(type(node.op))
            if op is None:
                sym = _REFUSED_BINOPS.get(type(node.op), type(node.op).__name__)
                raise self.fail(f"operator {sym!r} is not allowed (only + - * /)", node)
            return _Arith(op, self.numeric(node.left, f"{op!r}"), self.numeric(node.right, f"{op!r}"))
        if isinstance(node, ast.Compare):
            return self.compare(node)
        if isinstance(node, ast.BoolOp):
            conj = isinstance(node.op, ast.And)
            word = "'and'" if conj else "'or'"
            return _Junction(conj, tuple(self.condition(v, word) for v in node.values))
        if isinstance(node, ast.Call):
            return self.call(node)
        what = _REFUSED.get(type(node), f"{type(node).__name__} expressions")
        raise self.fail(f"{what} not allowed", node)

    def constant(self, node: ast.Constant) -> _Node:
        v = node.value
        if isinstance(v, bool):
            return _Boolean(v)
        if isinstance(v, (int, float)):
            try:
                x = float(v)
            except OverflowError:
                x = math.inf
            if not math.isfinite(x):
                raise self.fail("number literals must be finite", node)
            return _Number(x, repr(v))
        kind = {str: "strings", bytes: "bytes", complex: "complex numbers"}.get(type(v), f"{v!r}")
        raise self.fail(f"{kind} not allowed", node)

    def compare(self, node: ast.Compare) -> _Node:
        operands = [self.numeric(node.left, "a comparison")]
        pairs = []
        for op, right in zip(node.ops, node.comparators):
            sym = _CMPOPS.get(type(op))
            if sym is None:
                raise self.fail(f"comparison {type(op).__name__} is not allowed (only < <= > >= == !=)", right)
            operands.append(self.numeric(right, "a comparison"))
            pairs.append(_Compare(sym, operands[-2], operands[-1]))
        return pairs[0] if len(pairs) == 1 else _Junction(True, tuple(pairs))

    def call(self, node: ast.Call) -> _Node:
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS + _TEMPORAL:
            who = repr(node.func.id) if isinstance(node.func, ast.Name) else repr(ast.unparse(node.func))
            raise self.fail(f"call of {who} not allowed; the functions are {', '.join(_FUNCTIONS + _TEMPORAL)}",
                            node)
        name = node.func.id
        if node.keywords:
            raise self.fail(f"keyword arguments not allowed in {name}()", node.keywords[0].value)
        for a in node.args:
            if isinstance(a, ast.Starred):
                raise self.fail("starred arguments not allowed", a)
        args = node.args
        if name == "abs":
            if len(args) != 1:
                raise self.fail(f"abs() takes one argument, got {len(args)}", node)
            return _Call("abs", (self.numeric(args[0], "abs()"),))
        if name in ("min", "max"):
            if len(args) < 2:
                raise self.fail(f"{name}() takes two or more arguments, got {len(args)}", node)
            return _Call(name, tuple(self.numeric(a, f"{name}()") for a in args))
        if len(args) != 3:
            raise self.fail(f"{name}() takes (condition, a, b), got {len(args)} arguments", node)
        phi = self.condition(args[0], f"{name}()")
        bounds = []
        for a in args[1:]:
            if not (isinstance(a, ast.Constant) and isinstance(a.value, (int, float))
                    and not isinstance(a.value, bool)):
                raise self.fail(f"{name}() bounds must be non-negative number literals (seconds)", a)
            try:
                x = float(a.value)
            except OverflowError:
                x = math.inf
            if not (math.isfinite(x) and 0 <= x <= MAX_BOUND):
                raise self.fail(f"{name}() bounds must be non-negative and at most {MAX_BOUND:g} s", a)
            bounds.append((x, repr(a.value)))
        (lo, lo_text), (hi, hi_text) = bounds
        if lo > hi:
            raise self.fail(f"{name}() needs a <= b, got [{lo_text}, {hi_text}]", args[1])
        return _Temporal(name, phi, lo, hi, lo_text, hi_text)


def _depth(root: ast.AST) -> tuple[int, int]:
    """The depth of the syntax tree below ``root`` (``root`` alone is 1) and the 0-based column of
    the node at the first depth beyond :data:`MAX_DEPTH` (or of the deepest node), found without
    recursion."""
    deepest, column = 0, 0
    stack = [(root, 1)]
    while stack:
        node, d = stack.pop()
        if d > deepest:
            deepest, column = d, getattr(node, "col_offset", column)
            if deepest > MAX_DEPTH:
                break
        stack.extend((child, d + 1) for child in ast.iter_child_nodes(node))
    return deepest, column


def parse_expression(text: str) -> Expr:
    """Parse an assessment expression (grammar in the module docstring and docs/assessments.md).

    Raises :class:`ExpressionError` with the 1-based column of the offending construct for a
    syntax error, anything outside the whitelist, and a type error (a condition where a number is
    needed or the reverse); for a text longer than :data:`MAX_LENGTH` characters; and for a
    syntax tree deeper than :data:`MAX_DEPTH` (the column of the first node too deep; the
    message then leaves out the text). Nothing is evaluated: only ``ast.parse`` reads the text."""
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    if not text.strip():
        raise ExpressionError("empty expression", text)
    lead = len(text) - len(text.lstrip())
    body = text.strip()
    try:
        # Stripped: ast.parse refuses leading blanks ("unexpected indent").
        tree = ast.parse(body, mode="eval")
    except SyntaxError as e:
        # offset 0 means "at the end of the input"; columns count in the text as written.
        col = lead + (e.offset if e.offset else len(body) + 1)
        raise ExpressionError(f"syntax error: {e.msg}", text, col) from None
    except ValueError as e:  # null bytes
        raise ExpressionError(f"cannot parse: {e}", text) from None
    except (RecursionError, MemoryError):  # Python's own parser gave up on the nesting
        raise ExpressionError(f"expression nested too deeply (at most {MAX_DEPTH} levels)") from None
    deepest, column = _depth(tree.body)
    if deepest > MAX_DEPTH:
        # without the text: it is long, and the column says where
        raise ExpressionError(f"expression nested deeper than {MAX_DEPTH} levels (at column {lead + column + 1})")
    parser = _Parser(text)
    if lead:
        for node in ast.walk(tree):
            if hasattr(node, "col_offset"):
                node.col_offset += lead
    try:
        root = parser.walk(tree.body)
    except RecursionError:
        raise ExpressionError("expression nested too deeply", text) from None
    return Expr(text, root)


# ---------------------------------------------------------------------------------------------
# units


@dataclass(frozen=True)
class UnitMismatch:
    """Two operands of ``+``, ``-``, a comparison or ``min``/``max`` whose units differ: the
    subexpression ``where``, each side's text and unit, and the signals each side reads."""

    where: str
    left: str
    left_unit: str
    right: str
    right_unit: str
    signals: tuple[str, ...]
    scale_only: bool = False      # the same dimension in another scale (m/s and km/h)

    @property
    def message(self) -> str:
        why = ("the same dimension at another scale, and an expression converts nothing" if self.scale_only
               else "incompatible units")
        return f"{self.where!r}: {self.left} is in {self.left_unit}, {self.right} in {self.right_unit}: {why}"


# a number literal: it takes the unit of what it is added to or compared with (and scales it)
_FREE = "number"
# a signal without a declared unit, or with one that is not parsed: nothing is checked through it
_UNKNOWN = "unknown"
_PRED = "predicate"


def unit_mismatches(expr: Expr, units: Mapping[str, str | None]) -> list[UnitMismatch]:
    """The places where ``expr`` adds, subtracts, compares, or takes the min/max of operands in
    different units, given each signal's unit string (``units``: signal -> unit, None for none).

    Rules (docs/requirements.md, "Units"): a signal has its declared unit (:func:`mbd.units.parse_unit`);
    a number literal takes the unit of the operand it meets (``v < 1`` bounds ``v`` in its unit;
    ``2 * v`` is in ``v``'s unit); ``*`` and ``/`` combine the units (``v / v_ref`` is
    dimensionless, ``1 / t`` is per second); ``abs`` and ``-x`` keep it; ``+``, ``-``,
    comparisons and ``min``/``max`` need the same unit on every side -- the same dimension and
    the same scale, since nothing is converted (``m/s`` and ``km/h`` differ). Dimensionless
    quantities (``1``, ``%``... and ratios) combine with each other and with numbers; an angle
    (``rad``, ``deg``) is not dimensionless here (``mbd.units``). A signal with no declared
    unit, or one the unit table does not know, is not checked."""
    found: list[UnitMismatch] = []
    _unit(expr.root, units, found)
    return found


def _unit(node: _Node, units: Mapping[str, str | None], found: list[UnitMismatch]) -> Unit | str:
    if isinstance(node, _Number):
        return _FREE
    if isinstance(node, _Boolean):
        return _PRED
    if isinstance(node, _Signal):
        try:
            u = parse_unit(units.get(node.name))
        except UnitError:
            return _UNKNOWN
        return _UNKNOWN if u is None else u
    if isinstance(node, _Negate):
        return _unit(node.operand, units, found)
    if isinstance(node, _Arith):
        a, b = _unit(node.left, units, found), _unit(node.right, units, found)
        if node.op in "+-":
            return _agree(node, [(node.left, a), (node.right, b)], found)
        if _UNKNOWN in (a, b):
            return _UNKNOWN
        if a == _FREE and b == _FREE:
            return _FREE
        ua = a if isinstance(a, Unit) else DIMENSIONLESS
        ub = b if isinstance(b, Unit) else DIMENSIONLESS
        if b == _FREE:
            return ua                      # a number scales a quantity: v * 2, v / 2
        return ua * ub if node.op == "*" else ua / ub
    if isinstance(node, _Call):
        us = [(a, _unit(a, units, found)) for a in node.args]
        return us[0][1] if node.function == "abs" else _agree(node, us, found)
    if isinstance(node, _Compare):
        _agree(node, [(node.left, _unit(node.left, units, found)), (node.right, _unit(node.right, units, found))],
               found)
        return _PRED
    for c in node.children():
        _unit(c, units, found)
    return _PRED


def quantity_unit(expr: Expr, units: Mapping[str, str | None]) -> Unit | None:
    """The unit of what ``expr`` measures, by the rules of :func:`unit_mismatches`: of its value
    for a numeric expression (``abs(v - v_ref)``: m/s; ``v / v_ref``: dimensionless; ``v * 3.6``:
    m/s, a number scales and converts nothing); for a condition, of its robustness: the common unit
    of the two sides of a comparison (``v / v_ref < 1.1``: dimensionless), and of ``not``,
    ``always``/``eventually``, ``and``/``or`` the unit of their operands when they all agree.

    None when there is no one unit: only numbers (``2 < 3``), a signal without a declared or
    parsable unit, operands in different units (refused when a requirement file is checked), or
    ``and``/``or`` of comparisons in different units (``v < 25 and grade < 10``: the robustness
    is in m/s at some samples and in deg at others)."""
    found: list[UnitMismatch] = []
    u = _measured_unit(expr.root, units, found)
    return u if isinstance(u, Unit) and not found else None


def unit_text(expr: Expr, units: Mapping[str, str | None]) -> str:
    """The unit a value or margin of ``expr`` is shown with (:func:`quantity_unit`): its text,
    written as a signal of the expression declares it when one has that very unit (``v * v / v``
    is shown in m/s, not ``m/s*m/s/(m/s)``); empty for none and for a plain number (dimensionless
    at scale 1: ``1``, ``-``, a ratio such as ``v / v_ref``; ``%`` is shown)."""
    u = quantity_unit(expr, units)
    if u is None or (u.dimensionless and math.isclose(u.scale, 1.0, rel_tol=1e-12)):
        return ""
    for name in sorted(expr.names):
        try:
            declared = parse_unit(units.get(name))
        except UnitError:
            continue
        if declared is not None and declared.same(u):
            return declared.text
    return u.text


def _measured_unit(node: _Node, units: Mapping[str, str | None], found: list[UnitMismatch]) -> Unit | str:
    """The unit of a numeric node's value, or of a predicate's robustness (:func:`quantity_unit`)."""
    if not node.predicate:
        return _unit(node, units, found)
    if isinstance(node, _Boolean):
        return _FREE                       # +-inf: in any unit
    if isinstance(node, _Compare):
        return _agree(node, [(node.left, _unit(node.left, units, found)),
                             (node.right, _unit(node.right, units, found))], found)
    parts = [_measured_unit(c, units, found) for c in node.children()]   # not, and/or, always/eventually
    known = [u for u in parts if isinstance(u, Unit)]
    if _UNKNOWN in parts or any(not known[0].same(u) for u in known[1:]):
        return _UNKNOWN
    return known[0] if known else _FREE


def _agree(node: _Node, operands: list[tuple[_Node, Unit | str]], found: list[UnitMismatch]) -> Unit | str:
    """The common unit of operands that must have one; a mismatch is recorded against the first
    operand with a unit."""
    first: tuple[_Node, Unit] | None = None
    unknown = False
    for n, u in operands:
        if u == _UNKNOWN:
            unknown = True
        if not isinstance(u, Unit):
            continue
        if first is None:
            first = (n, u)
        elif not first[1].same(u):
            f, fu = first
            found.append(UnitMismatch(node.text(), f.text(), _shown(fu), n.text(), _shown(u),
                                      tuple(sorted(f.names() | n.names())), scale_only=fu.compatible(u)))
    if first is not None:
        return first[1]
    return _UNKNOWN if unknown else _FREE


def _shown(u: Unit) -> str:
    return u.text
