"""The C backend of the step IR: a component's program printed as C99 statements.

Each IR op becomes one ``const`` local computed by one C expression whose value is exactly what
``mbd.fixpt`` computes (``docs/fixed-point.md``); the Python backend runs the same IR, so the two
agree bit for bit by construction, and the tests prove it on compiled code.

How fixed-point ops are printed without undefined behaviour:

* Every integer intermediate carries its exact range (from the operand types). Its C type is the
  narrowest of ``int32_t`` / ``int64_t`` that holds the range *with headroom* for a rounding bias
  or a negation; an intermediate that needs more than 63 bits is a :class:`CodegenError`.
  Operands are cast to that type before the operation, so C's integer promotions (16-bit ``int``
  on the ECM16 profile) never decide a width, and no signed operation can overflow.
* On a profile without int64_t (``has_int64=False``) an intermediate that needs more than 32 bits
  is an ``mbd_wide`` (two ``uint32_t`` words) and each operation on it a call of the runtime's
  32-bit-only wide helpers, which compute exactly what the int64_t expression computes.
* Binary points are aligned by multiplying by a power of two, never by shifting a negative value.
* Rounding right shifts, rounding divisions, saturation and wrapping are the helpers of
  ``codegen/runtime/mbd_fixpt.h`` (``mbd_shr_<mode>``, ``mbd_div_<mode>``, ``mbd_sat``,
  ``mbd_wrap_s``/``mbd_wrap_u``); a saturation the range analysis proves unnecessary is left out,
  exactly as ``mbd.fixpt`` leaves it out.
* Division by zero is decided before dividing (``b == 0 ? extreme : quotient``).

Floating-point ops are IEEE expressions, in the same association as the Python backend; ``single``
results are rounded through ``(float)`` from a double computation, as ``mbd.fixpt`` does.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import mbd.ir
from codegen.cast import (CAssign, CBinary, CCall, CCast, CComment, CDecl, CExpr, CFunction, CIdent, CLine,
                          CLiteral, CMember, CParam, CParen, CStmt, CTernary, CText, CUnary, Trace, expr_text,
                          is_atom, render_function, stmt_exprs, walk)
from codegen.ccode import CField, ComponentCode, CRate
from codegen.names import NameTable, c_comment, c_identifier, requirement_ids, requirement_tag
from mbd.compiler import Program, Rate
from mbd.errors import CodegenError
from mbd.intervals import Interval
from mbd.ir import Op, Var
from mbd.ir import C_COMPONENT_OPS, check_supported
from mbd.schedule import tick_plan
from mbd.types import DOUBLE, DataType, fixdt

_UFIX1 = fixdt(False, 1, 0)
_I64 = (-(1 << 63), (1 << 63) - 1)
_C_MATH = {"sqrt": "sqrt", "exp": "exp", "log": "log", "sin": "sin", "cos": "cos", "tan": "tan",
           "tanh": "tanh", "atan": "atan", "atan2": "atan2", "pow": "pow", "floor": "floor", "ceil": "ceil"}


def ctype(t: DataType) -> str:
    """The C type that holds a stored value of ``t``."""
    if t.is_bool:
        return "bool"
    if t.is_float:
        return "double" if t.word == 64 else "float"
    for w in (8, 16, 32):
        if t.word <= w:
            return f"{'' if t.signed else 'u'}int{w}_t"
    raise CodegenError(f"no C type holds {t.name}")


def int_literal(v: int, ct: str = "") -> str:
    """An integer literal that is valid C on every profile (16-bit int included)."""
    v = int(v)
    if ct in ("", "int32_t", "int16_t", "int8_t"):
        if -(1 << 15) < v < (1 << 15):
            return str(v)
        if -(1 << 31) < v < (1 << 31):
            return f"INT32_C({v})"
        if v == -(1 << 31):
            return "INT32_MIN"
    if ct.startswith("uint"):
        if 0 <= v < (1 << 16):
            return f"{v}u"
        return f"UINT32_C({v})"
    if v == -(1 << 63):
        return "INT64_MIN"
    return f"INT64_C({v})"


def float_literal(x: float, single: bool = False) -> str:
    if math.isnan(x):
        return "(0.0 / 0.0)" if not single else "((float)(0.0 / 0.0))"
    if math.isinf(x):
        s = "HUGE_VAL" if x > 0 else "(-HUGE_VAL)"
        return s if not single else f"((float){s})"
    r = repr(float(x))
    if "e" not in r and "." not in r:
        r += ".0"
    return f"{r}f" if single else r


def literal(v: Any, t: DataType) -> str:
    """A C literal for the stored value ``v`` of ``t``: the text of :func:`lit`, carrying that node
    (:class:`codegen.cast.CText`), so a struct member initialized with it keeps its stored value
    and type."""
    return CText(_literal_text(v, t), lit(v, t))


def _literal_text(v: Any, t: DataType) -> str:
    if t.is_bool:
        return "true" if v else "false"
    if t.is_float:
        return float_literal(float(v), single=t.word == 32)
    ct = ctype(t)
    if ct in ("int32_t", "uint32_t"):
        return int_literal(v, ct)
    return f"({ct}){int_literal(v, ct)}"


# ----------------------------------------------------------------- literal nodes
def int_lit(v: int, ct: str = "") -> CLiteral:
    """:func:`int_literal` as a node: the integer ``v`` written for C type ``ct``."""
    return CLiteral(int_literal(v, ct), int(v), None, ct)


def float_lit(x: float, single: bool = False) -> CLiteral:
    """:func:`float_literal` as a node."""
    return CLiteral(float_literal(x, single), float(x), None, "float" if single else "double")


def lit(v: Any, t: DataType) -> CLiteral:
    """:func:`literal` as a node: the stored value ``v`` of ``t``, with ``t``."""
    return CLiteral(_literal_text(v, t), v, t, ctype(t))


def _uint(v: int) -> CLiteral:
    """A small unsigned count (a shift distance, a word length): ``12u``."""
    return CLiteral(f"{int(v)}u", int(v), None, "unsigned")


def _plain(v: int) -> CLiteral:
    """A small signed int argument (a fraction length, an exponent, a flag), in decimal."""
    return CLiteral(str(int(v)), int(v), None, "int")


_ZERO = _plain(0)


def scaling(t: DataType) -> str:
    """A human description of a type's scaling, for comments."""
    if t.is_float:
        return t.name
    if t.is_bool:
        return "boolean"
    lsb = 2.0 ** -t.frac
    return f"{t.name}, real = stored * 2^{-t.frac} (LSB {lsb:g})"


@dataclass(frozen=True)
class _Int:
    """An exact integer intermediate: a C expression of C type ``c``, the interval of its values
    (:mod:`mbd.intervals`, the analysis ``mbd.fixpt`` elides saturation with) and its fraction
    length."""

    expr: CExpr
    r: Interval
    frac: int
    c: str


def _int_ctype(r: Interval, headroom: int = 0) -> str:
    """The narrowest of int32_t / int64_t that holds ``r`` widened by ``headroom`` on both sides."""
    r = r.widen(headroom)
    if r.fits_signed(32):
        return "int32_t"
    if r.fits_signed(64):
        return "int64_t"
    raise CodegenError(f"an intermediate in [{r.lo}, {r.hi}] needs more than 64 bits")


#: the C type of a wide intermediate on a profile without int64_t: the runtime's ``mbd_wide``, an
#: exact two's-complement 64-bit integer in two uint32_t words (``mbd_fixpt.h``, ``MBD_HAS_INT64 0``)
WIDE = "mbd_wide"


def _suffix(ct: str) -> str:
    """The helper suffix of an intermediate's C type: ``i32``, ``i64``, or ``w`` (:data:`WIDE`)."""
    return "i32" if ct == "int32_t" else ("w" if ct == WIDE else "i64")


def _wide_lit(v: int) -> CExpr:
    """The wide integer ``v`` (in [-2^63, 2^63 - 1]) as an expression of :data:`WIDE`: sign-extended
    from an int32_t literal when it fits, else its two words."""
    if -(1 << 31) <= v < (1 << 31):
        return CCall("mbd_wide_of_i32", (int_lit(v, "int32_t"),))
    u = v % (1 << 64)
    return CCall("mbd_wide_make", (int_lit(u >> 32, "uint32_t"), int_lit(u & 0xFFFFFFFF, "uint32_t")))


def _lit_ct(v: int, ct: str) -> CExpr:
    """The integer ``v`` as an operand of C type ``ct`` (:func:`int_lit`, or :func:`_wide_lit`)."""
    return _wide_lit(v) if ct == WIDE else int_lit(v, ct)


_WIDE_HELPERS = ("mbd_wide_of_i32", "mbd_wide_of_u32", "mbd_wide_make", "mbd_wide_to_i32", "mbd_wide_lo")


def _cast(x: _Int, ct: str) -> CExpr:
    """``x`` as an operand of C type ``ct``: parenthesized unless an atom, then cast if its type
    is another (the cast applies to the value, before any operation on it). Into or out of
    :data:`WIDE` the conversion is a runtime call (``mbd_wide_of_i32``/``_of_u32`` widen,
    ``mbd_wide_to_i32``/``mbd_wide_lo`` narrow a value the range analysis says fits ``ct``)."""
    if x.c == ct == WIDE:   # a helper's argument: no parentheses needed
        return x.expr
    e = x.expr if is_atom(x.expr) else CParen(x.expr)
    if x.c == ct:
        return e
    if ct == WIDE:   # widen: sign- or zero-extend into the word pair
        return CCall("mbd_wide_of_u32" if x.c == "uint32_t" else "mbd_wide_of_i32", (x.expr,))
    if x.c == WIDE:  # narrow a wide value that fits ct (the callers' range analysis says it does)
        if ct == "uint32_t":
            return CCall("mbd_wide_lo", (x.expr,))
        n = CCall("mbd_wide_to_i32", (x.expr,))
        return n if ct == "int32_t" else CCast(ct, n, wrap="never")
    return CCast(ct, e, wrap="never")


def _name_node(name: "str | CExpr") -> CExpr:
    """A var's C name as a node; a name given as text (the closed loop's ``s3``, ``v12``) is an
    identifier."""
    return CIdent(name) if isinstance(name, str) else name


def _table_function(ret: str, name: str, params: Sequence[tuple[str, str]], lines: Sequence[str]) -> CFunction:
    """A static lookup-table function; ``lines`` are its body, each indented by four spaces per
    level from the function's own column (several lines may be joined by ``\\n``)."""
    body = []
    for text in lines:
        for ln in text.split("\n"):
            stripped = ln.lstrip(" ")
            body.append(CLine(stripped, (len(ln) - len(stripped)) // 4 - 1))
    return CFunction(ret, name, tuple(CParam(t, n) for t, n in params), tuple(body), static=True)


def op_kinds() -> tuple[str, ...]:
    """Every op kind of the IR, as ``mbd.ir`` declares them (the ``OpKind`` enum where it exists,
    else the keys of ``OP_KINDS``)."""
    kinds = getattr(mbd.ir, "OpKind", None)
    if kinds is not None:
        return tuple(str(getattr(k, "value", k)) for k in kinds)
    return tuple(str(getattr(k, "value", k)) for k in mbd.ir.OP_KINDS)


def check_printer_complete(cls: type) -> None:
    """Raise :class:`CodegenError` unless ``cls`` has a ``_print_<kind>`` method for every op kind
    of the IR (:func:`op_kinds`); run on :class:`_Printer` when this module is imported, so an op
    kind added to the IR without a C printing stops the import, not a print halfway through."""
    missing = [k for k in op_kinds() if not callable(getattr(cls, f"_print_{k}", None))]
    if missing:
        raise CodegenError(f"{cls.__name__} has no C printing for IR op kind(s) {', '.join(missing)} "
                           f"(define _print_<kind> for each)")


class _Printer:
    """Prints the ops of one program as C expression nodes; collects the runtime helpers they call
    and the static lookup-table functions they define.

    One method per op kind, ``_print_<kind>(op)``, returns the node of the op's value
    (:func:`check_printer_complete` holds every kind to having one). :meth:`node` dispatches;
    :meth:`expr` is the same rendered as text."""

    def __init__(self, names: "Mapping[int, str | CExpr]", prefix: str = "mbd", wide: bool = False):
        #: var id -> its C name: a node, or an identifier as text
        self.names = names
        #: the prefix of the static functions this printer defines (``<prefix>_lut_<n>``): the C
        #: name of the component or of the closed loop, so that two printed programs compiled
        #: into one translation unit (accelerated SIL) never define the same name
        self.prefix = prefix
        self.helpers: set[str] = set()
        self.uses_float = False
        self.uses_math = False
        #: the static lookup-table functions the expressions call, one per lookup op: each the C
        #: text of a :class:`codegen.cast.CFunction` carrying that node (the closed-loop printer
        #: places the text in its unit; a component's ``tables`` are printed from the nodes)
        self.tables: list[str] = []
        self.table_of_op: dict[int, str] = {}
        #: set when an expression printed since it was last cleared uses a 64-bit integer (an
        #: ``int64_t`` intermediate, an ``_i64`` helper): what a profile without int64 refuses
        self.int64 = False
        #: the profile has no int64_t: an intermediate beyond 32 bits is a :data:`WIDE` value, and
        #: its operations are calls of the runtime's 32-bit-only wide helpers (``mbd_fixpt.h``)
        self.wide = wide

    def name(self, v: Var) -> CExpr:
        return _name_node(self.names[v.id])

    # ----------------------------------------------------------------- entry points
    def node(self, op: Op) -> CExpr:
        """The C expression node of the value ``op`` computes."""
        return getattr(self, f"_print_{getattr(op.kind, 'value', op.kind)}")(op)

    def expr(self, op: Op) -> str:
        """:meth:`node` rendered as C text."""
        return expr_text(self.node(op))

    def _define(self, fn: CFunction) -> None:
        self.tables.append(CText(render_function(fn), fn))

    # ----------------------------------------------------------------- integer building blocks
    def _ctype(self, r: Interval, headroom: int = 0) -> str:
        """:func:`_int_ctype`, noting a 64-bit choice in :attr:`int64`; on a profile without
        int64_t (:attr:`wide`) that choice is :data:`WIDE` instead."""
        ct = _int_ctype(r, headroom)
        if ct == "int64_t" and self.wide:
            return WIDE
        self.int64 = self.int64 or ct == "int64_t"
        return ct

    def _wcall(self, name: str, *args: CExpr) -> CCall:
        """A call of the wide helper ``name`` (noted in :attr:`helpers`)."""
        self.helpers.add(name)
        return CCall(name, tuple(args))

    def val(self, v: Var) -> _Int:
        t = _UFIX1 if v.type.is_bool else v.type
        return _Int(self.name(v), Interval.of_type(t), t.frac, ctype(v.type))

    def scale(self, x: _Int, k: int) -> _Int:
        """x * 2**k for k >= 0 (a multiplication: never a shift of a negative value)."""
        if k == 0:
            return x
        r = x.r.scale(k)
        ct = self._ctype(r)
        if ct == WIDE:   # x * 2^k modulo 2^64 is the exact product: it is in range
            return _Int(self._wcall("mbd_wide_shl", _cast(x, ct), _uint(k)), r, x.frac + k, ct)
        return _Int(CBinary("*", _cast(x, ct), int_lit(1 << k, ct)), r, x.frac + k, ct)

    def align(self, a: _Int, b: _Int) -> tuple[_Int, _Int]:
        f = max(a.frac, b.frac)
        return self.scale(a, f - a.frac), self.scale(b, f - b.frac)

    def binary(self, a: _Int, b: _Int, op: str) -> _Int:
        if op == "*":
            r, frac = a.r * b.r, a.frac + b.frac
        else:
            r, frac = (a.r + b.r if op == "+" else a.r - b.r), a.frac
        ct = self._ctype(r)
        if ct == WIDE:
            name = {"+": "mbd_wide_add", "-": "mbd_wide_sub", "*": "mbd_wide_mul"}[op]
            return _Int(self._wcall(name, _cast(a, ct), _cast(b, ct)), r, frac, ct)
        return _Int(CBinary(op, _cast(a, ct), _cast(b, ct)), r, frac, ct)

    def requantize(self, x: _Int, out: DataType, rnd: str, ovf: str) -> CExpr:
        """The stored value of ``out`` for the exact value x * 2**-x.frac (rnd, then ovf)."""
        if out.is_bool:
            if x.c == WIDE:
                return CBinary("!=", self._wcall("mbd_wide_cmp", x.expr, _wide_lit(0)), _ZERO)
            return CBinary("!=", CParen(x.expr), _ZERO)
        s = x.frac - out.frac
        if s > 0:
            # headroom for the rounding bias and for the negation of the portable floor shift
            ct = self._ctype(x.r, headroom=(1 << s) if rnd != "floor" else 1)
            if ct == "int32_t" and s > 30:
                # the i32 helpers shift by at most 30 bits
                if self.wide:
                    ct = WIDE
                else:
                    ct = "int64_t"
                    self.int64 = True
            if s > 62:
                raise CodegenError(f"a right shift by {s} bits (more than the runtime's 62)")
            name = f"mbd_shr_{rnd}_{_suffix(ct)}"
            self.helpers.add(name)
            x = _Int(CCall(name, (_cast(x, ct), _uint(s))), x.r.shr(s), out.frac, ct)
        elif s < 0:
            if ovf == "saturate" and (x.r.lo << -s < _I64[0] // 2 or x.r.hi << -s > _I64[1] // 2):
                # pre-saturate on the input grid so that the scaled value stays in 64 bits;
                # values beyond the output's range saturate the same either way
                k = -s
                pre = Interval(-((-out.min_stored) >> k) - 1, (out.max_stored >> k) + 1)
                ct = self._ctype(x.r.hull(pre))
                self.helpers.add(f"mbd_sat_{_suffix(ct)}")
                x = _Int(CCall(f"mbd_sat_{_suffix(ct)}", (_cast(x, ct), _lit_ct(pre.lo, ct), _lit_ct(pre.hi, ct))),
                         x.r.clamp(pre), x.frac, ct)
            x = self.scale(x, -s)
        ct_out = ctype(out)
        if x.r.fits(out):
            return _cast(x, ct_out)
        if ovf == "saturate":
            ct = self._ctype(x.r.hull(Interval.of_type(out)))
            name = f"mbd_sat_{_suffix(ct)}"
            self.helpers.add(name)
            if ct == WIDE:
                sat = CCall(name, (_cast(x, ct), _wide_lit(out.min_stored), _wide_lit(out.max_stored)))
                return _cast(_Int(sat, Interval.of_type(out), x.frac, WIDE), ct_out)
            return CCast(ct_out, CCall(name, (_cast(x, ct), int_lit(out.min_stored, ct), int_lit(out.max_stored, ct))),
                         wrap="never")
        if self.wide:
            name = f"mbd_wrap_{'s' if out.signed else 'u'}_w"
            self.helpers.add(name)
            return CCast(ct_out, CCall(name, (_cast(x, WIDE), _uint(out.word))), wrap="never")
        name = f"mbd_wrap_{'s' if out.signed else 'u'}_i64"
        self.helpers.add(name)
        self.int64 = True
        return CCast(ct_out, CCall(name, (_cast(x, "int64_t"), _uint(out.word))), wrap="never")

    # ----------------------------------------------------------------- one method per op kind
    def _print_const(self, op: Op) -> CExpr:
        return lit(op.attrs["value"], op.dst.type)

    def _print_param(self, op: Op) -> CExpr:
        raise AssertionError("printed by the caller (a calibration member)")

    def _print_input(self, op: Op) -> CExpr:
        raise AssertionError("printed by the caller (an input member)")

    def _print_state(self, op: Op) -> CExpr:
        raise AssertionError("printed by the caller (a state member)")

    def _print_update(self, op: Op) -> CExpr:
        raise AssertionError("printed by the caller (a state commit)")

    def _print_derivative(self, op: Op) -> CExpr:
        raise AssertionError("printed by the caller (an integration stage)")

    def _print_time(self, op: Op) -> CExpr:
        raise CodegenError(f"{op.origin}: a component cannot read the simulation time in C")

    def _print_not(self, op: Op) -> CExpr:
        return CUnary("!", self.name(op.args[0]))

    def _print_and(self, op: Op) -> CExpr:
        return self._logical(op, "&&")

    def _print_or(self, op: Op) -> CExpr:
        return self._logical(op, "||")

    def _logical(self, op: Op, c: str) -> CExpr:
        a, b = op.args
        return self.name(a) if a.id == b.id else CBinary(c, self.name(a), self.name(b))

    def _print_xor(self, op: Op) -> CExpr:
        # x xor x never reaches the printer: the compiler folds it to false
        # (mbd.compiler._fold_self_comparisons), so this is never a self-comparison
        return CBinary("!=", self.name(op.args[0]), self.name(op.args[1]))

    def _print_select(self, op: Op) -> CExpr:
        c, a, b = (self.name(v) for v in op.args)
        return CTernary(c, a, b)

    def _print_cmp(self, op: Op) -> CExpr:
        a, c = op.args, op.attrs["op"]
        # a fixed or integer value compared with itself, and a double with < or >, is folded
        # to its constant by the compiler (mbd.compiler._fold_self_comparisons)
        if _floating(op):
            if a[0].id == a[1].id:
                # a double compared with itself: x <= x, x >= x and x == x are true unless x is
                # NaN, so they are printed as the NaN test x == x (and != as x != x), which
                # neither compilers nor cppcheck call tautological
                x = self.to_double(a[0])
                return CBinary("!=" if c == "!=" else "==", x, x)
            return CBinary(c, self.to_double(a[0]), self.to_double(a[1]))
        x, y = self.align(self.val(a[0]), self.val(a[1]))
        ct = self._ctype(x.r.hull(y.r))
        if ct == WIDE:
            return CBinary(c, self._wcall("mbd_wide_cmp", _cast(x, ct), _cast(y, ct)), _ZERO)
        return CBinary(c, _cast(x, ct), _cast(y, ct))

    def _print_call(self, op: Op) -> CExpr:
        self.uses_float = self.uses_math = True
        call = CCall(_C_MATH[op.attrs["func"]], tuple(self.to_double(v) for v in op.args))
        return self.from_double(call, op.dst.type, "nearest", "saturate")

    def _print_min(self, op: Op) -> CExpr:
        return self._minmax(op, "<=")

    def _print_max(self, op: Op) -> CExpr:
        return self._minmax(op, ">=")

    def _minmax(self, op: Op, c: str) -> CExpr:
        a, dt, at = op.args, op.dst.type, op.attrs
        if a[0].id == a[1].id:
            # min(x, x) = max(x, x) = x (also NaN for NaN), converted to the output type: no
            # self-comparison in the C
            if _floating(op):
                self.uses_float = True
                return self.from_double(self.to_double(a[0]), dt, at["rnd"], at["ovf"])
            return self.requantize(self.val(a[0]), dt, at["rnd"], at["ovf"])
        if _floating(op):
            return self.float_op(op)
        x, y = self.align(self.val(a[0]), self.val(a[1]))
        r = x.r.hull(y.r)   # bounds min and max alike, as mbd.fixpt assumes
        ct = self._ctype(r)
        cx, cy = _cast(x, ct), _cast(y, ct)
        test = CBinary(c, self._wcall("mbd_wide_cmp", cx, cy), _ZERO) if ct == WIDE else CBinary(c, cx, cy)
        return self.requantize(_Int(CTernary(test, cx, cy), r, x.frac, ct), dt, at["rnd"], at["ovf"])

    def _print_convert(self, op: Op) -> CExpr:
        if _floating(op):
            return self.float_op(op)
        return self.requantize(self.val(op.args[0]), op.dst.type, op.attrs["rnd"], op.attrs["ovf"])

    def _print_add(self, op: Op) -> CExpr:
        return self._arith(op, "+")

    def _print_sub(self, op: Op) -> CExpr:
        return self._arith(op, "-")

    def _print_mul(self, op: Op) -> CExpr:
        return self._arith(op, "*")

    def _arith(self, op: Op, c: str) -> CExpr:
        if _floating(op):
            return self.float_op(op)
        x, y = self.val(op.args[0]), self.val(op.args[1])
        if c != "*":
            x, y = self.align(x, y)
        return self.requantize(self.binary(x, y, c), op.dst.type, op.attrs["rnd"], op.attrs["ovf"])

    def _print_div(self, op: Op) -> CExpr:
        if _floating(op):
            return self.float_op(op)
        return self.fixed_div(op.args[0], op.args[1], op.dst.type, op.attrs["rnd"], op.attrs["ovf"])

    def _print_neg(self, op: Op) -> CExpr:
        if _floating(op):
            return self.float_op(op)
        x = self.val(op.args[0])
        r = -x.r
        ct = self._ctype(r)
        neg = self._wcall("mbd_wide_neg", _cast(x, ct)) if ct == WIDE else CUnary("-", _cast(x, ct))
        return self.requantize(_Int(neg, r, x.frac, ct), op.dst.type,
                               op.attrs["rnd"], op.attrs["ovf"])

    def _print_abs(self, op: Op) -> CExpr:
        if _floating(op):
            return self.float_op(op)
        x = self.val(op.args[0])
        # the C type holds the negation of the negative values and the value itself
        ct = self._ctype(Interval(-x.r.hi, max(-x.r.lo, x.r.hi)))
        cx = _cast(x, ct)
        neg = self._wcall("mbd_wide_neg", cx) if ct == WIDE else CUnary("-", cx)
        e = CTernary(CBinary("<", x.expr, _ZERO), neg, cx) if x.r.lo < 0 else cx
        return self.requantize(_Int(e, abs(x.r), x.frac, ct), op.dst.type, op.attrs["rnd"], op.attrs["ovf"])

    def _print_shift(self, op: Op) -> CExpr:
        if _floating(op):
            return self.float_op(op)
        x = self.val(op.args[0])
        return self.requantize(_Int(x.expr, x.r, x.frac - op.attrs["n"], x.c), op.dst.type,
                               op.attrs["rnd"], op.attrs["ovf"])

    def _print_lookup1d(self, op: Op) -> CExpr:
        """A call of a static function holding the table (fixpt.interpolator1d, exactly)."""
        at, x, out = op.attrs, op.args[0], op.dst.type
        bp, tb, tab, tt = at["bp"], at["bp_type"], at["table"], at["table_type"]
        floating = any(t.is_float for t in (x.type, tb, tt, out))
        if id(op) in self.table_of_op:  # the same op printed again (an RK4 stage): one table
            fn = self.table_of_op[id(op)]
            if floating:
                return self.from_double(CCall(fn, (self.to_double(x),)), out, at["rnd"], "saturate")
            return CCall(fn, (self.name(x),))
        fn = self.table_of_op[id(op)] = f"{self.prefix}_lut_{len(self.tables) + 1}"
        n = len(bp)
        if floating:
            self.uses_float = True
            b = [float(v) * (2.0 ** -tb.frac if tb.is_fixed else 1.0) for v in bp]
            t = [float(v) * (2.0 ** -tt.frac if tt.is_fixed else 1.0) for v in tab]
            body = [f"    /* {c_comment(op.origin)}: linear interpolation, ends clamped */",
                    f"    static const double bp[{n}] = {{{', '.join(float_literal(v) for v in b)}}};",
                    f"    static const double tv[{n}] = {{{', '.join(float_literal(v) for v in t)}}};",
                    f"    static const double dt[{n - 1}] = {{{', '.join(float_literal(t[i + 1] - t[i]) for i in range(n - 1))}}};",
                    f"    static const double db[{n - 1}] = {{{', '.join(float_literal(b[i + 1] - b[i]) for i in range(n - 1))}}};",
                    "    unsigned i = 0u;",
                    "    if (x != x) {",
                    "        return x;",
                    "    }",
                    "    x = x < bp[0] ? bp[0] : (x > bp[%d] ? bp[%d] : x);" % (n - 1, n - 1),
                    *(["    while (i + 2u < %du && bp[i + 1u] <= x) {" % n, "        ++i;", "    }"] if n > 2 else []),
                    "    return tv[i] + (x - bp[i]) * dt[i] / db[i];"]
            self._define(_table_function("double", fn, [("double", "x")], body))
            return self.from_double(CCall(fn, (self.to_double(x),)), out, at["rnd"], "saturate")
        if out.is_bool:
            raise CodegenError(f"{op.origin}: a lookup table with a boolean output is not printed as C")
        fx = (_UFIX1 if x.type.is_bool else x.type).frac
        f = max(fx, tb.frac)
        sx, sb = f - fx, f - tb.frac
        b = [v << sb for v in bp]
        k = out.frac - tt.frac
        d = [b[i + 1] - b[i] for i in range(n - 1)]
        dt = [tab[i + 1] - tab[i] for i in range(n - 1)]
        num_max = max(abs(tab[i]) * d[i] + d[i] * abs(dt[i]) for i in range(n - 1))
        big = max(num_max << max(k, 0), 2 * (max(d) << max(-k, 0)), abs(out.min_stored), out.max_stored)
        ct = self._ctype(Interval(-big, big), headroom=1)
        xr = Interval.of_type(x.type).scale(sx)
        xs = self._ctype(xr.hull(Interval(b[0], b[-1])))
        self._refuse_wide_lookup(op, xs)   # a wide table value type is printed below, a wide grid is not
        div = f"mbd_div_{at['rnd']}_{_suffix(ct)}"
        sat = f"mbd_sat_{_suffix(ct)}"
        self.helpers |= {div, sat}
        xin = ctype(x.type)
        num = f"(({ct})tv[i] * d + {_grid_difference('xv', 'bp[i]', xs, ct)} * ({ct})dv[i])"
        q = f"{div}({num} * {int_literal(1 << k, ct)}, d)" if k > 0 else (
            f"{div}({num}, d)" if k == 0 else f"{div}({num}, d * {int_literal(1 << -k, ct)})")
        scale = f" * {int_literal(1 << sx, xs)}" if sx else ""
        # clamp only the ends the input can pass (a comparison that is always false is noise)
        clamp = "x0"
        if xr.hi > b[-1]:
            clamp = f"(x0 > bp[{n - 1}] ? bp[{n - 1}] : x0)"
        if xr.lo < b[0]:
            clamp = f"x0 < bp[0] ? bp[0] : {clamp}"
        if ct == WIDE:
            body = self._lookup1d_wide_body(op, b, tab, dt, xs, f, k, scale, clamp, div, sat)
            self._define(_table_function(ctype(out), fn, [(xin, "x")], body))
            return CCall(fn, (self.name(x),))
        body = [f"    /* {c_comment(op.origin)}: linear interpolation, ends clamped, exact and rounded once "
                f"({at['rnd']}) to {out.name} */",
                f"    static const {xs} bp[{n}] = {{{', '.join(int_literal(v, xs) for v in b)}}};  /* on a 2^-{f} grid */",
                f"    static const {ct} tv[{n}] = {{{', '.join(int_literal(v, ct) for v in tab)}}};  /* {tt.name} */",
                f"    static const {ct} dv[{n - 1}] = {{{', '.join(int_literal(v, ct) for v in dt)}}};",
                f"    const {xs} x0 = ({xs})x{scale};",
                f"    const {xs} xv = {clamp};",
                "    unsigned i = 0u;",
                f"    {ct} d;",
                *([f"    while (i + 2u < {n}u && bp[i + 1u] <= xv) {{", "        ++i;", "    }"] if n > 2 else []),
                f"    d = {_grid_difference('bp[i + 1u]', 'bp[i]', xs, ct)};",
                f"    return ({ctype(out)}){sat}({q}, {int_literal(out.min_stored, ct)}, {int_literal(out.max_stored, ct)});"]
        self._define(_table_function(ctype(out), fn, [(xin, "x")], body))
        return CCall(fn, (self.name(x),))

    def _grid(self, v: Var, bp_type: DataType, bp: Sequence[int]) -> tuple[list[int], str, int, str]:
        """One input of an integer lookup: the breakpoints on the common grid of the input and the
        breakpoint type, the C type holding both, the input's scale factor to that grid, and the
        clamp expression of ``x0`` (the scaled input) into ``[bp[0], bp[-1]]``, written ``{a}``
        for the breakpoint array (only the ends the input can pass are tested: a comparison
        that is always false is noise)."""
        xt = _UFIX1 if v.type.is_bool else v.type
        f = max(xt.frac, bp_type.frac)
        sx, sb = f - xt.frac, f - bp_type.frac
        b = [q << sb for q in bp]
        xr = Interval.of_type(xt).scale(sx)
        xs = self._ctype(xr.hull(Interval(b[0], b[-1])))
        clamp = "x0"
        if xr.hi > b[-1]:
            clamp = f"(x0 > {{a}}[{len(b) - 1}] ? {{a}}[{len(b) - 1}] : x0)"
        if xr.lo < b[0]:
            clamp = f"x0 < {{a}}[0] ? {{a}}[0] : {clamp}"
        return b, xs, sx, clamp

    def _print_lookup2d(self, op: Op) -> CExpr:
        """A call of a static function holding the 2-D table: fixpt.interpolator2d, exactly (R14).

        Integer types: both inputs are clamped to their breakpoints; with x in segment i and y in
        segment j the numerator ``(dx-ex)(dy-ey) t_ij + ex(dy-ey) t_i+1,j + (dx-ex)ey t_i,j+1 +
        ex ey t_i+1,j+1`` and the denominator ``dx dy`` are exact integers, rounded once by one
        rounding division and saturated. The weights are non-negative and sum to ``dx dy``, so
        every partial sum is bounded by ``dx dy max|t|`` of the segment's corners: the C type is
        chosen for the largest such bound (and the scaling by ``2^k`` of the output grid), and an
        intermediate beyond 64 bits is a CodegenError. Floating types: the double evaluation of
        ``fixpt`` in its order (along x at columns j and j+1, then along y), NaN in -> NaN."""
        at, (x, y), out = op.attrs, op.args, op.dst.type
        bx, by, tab = at["bpx"], at["bpy"], at["table"]
        tbx, tby, tt = at["bpx_type"], at["bpy_type"], at["table_type"]
        floating = any(ty.is_float for ty in (x.type, y.type, tbx, tby, tt, out))
        call_args = (self.to_double(x), self.to_double(y)) if floating else (self.name(x), self.name(y))
        if id(op) in self.table_of_op:  # the same op printed again (an RK4 stage): one table
            fn = self.table_of_op[id(op)]
            return self.from_double(CCall(fn, call_args), out, at["rnd"], "saturate") if floating \
                else CCall(fn, call_args)
        fn = self.table_of_op[id(op)] = f"{self.prefix}_lut_{len(self.tables) + 1}"
        nx, ny = len(bx), len(by)
        origin = c_comment(op.origin)
        if floating:
            self.uses_float = True

            def real(q: Any, ty: DataType) -> float:
                return float(q) * (2.0 ** -ty.frac if ty.is_fixed else 1.0)

            rows = ",\n        ".join("{" + ", ".join(float_literal(real(q, tt)) for q in row) + "}" for row in tab)
            body = [f"    /* {origin}: bilinear interpolation, both inputs clamped; along x, then along y */",
                    f"    static const double bx[{nx}] = {{{', '.join(float_literal(real(q, tbx)) for q in bx)}}};",
                    f"    static const double by[{ny}] = {{{', '.join(float_literal(real(q, tby)) for q in by)}}};",
                    f"    static const double tv[{nx}][{ny}] = {{",
                    f"        {rows}",
                    "    };",
                    "    unsigned i = 0u;",
                    "    unsigned j = 0u;",
                    "    double u;",
                    "    double z0;",
                    "    double z1;",
                    "    if (x != x) {",
                    "        return x;",
                    "    }",
                    "    if (y != y) {",
                    "        return y;",
                    "    }",
                    f"    x = x < bx[0] ? bx[0] : (x > bx[{nx - 1}] ? bx[{nx - 1}] : x);",
                    f"    y = y < by[0] ? by[0] : (y > by[{ny - 1}] ? by[{ny - 1}] : y);",
                    *([f"    while (i + 2u < {nx}u && bx[i + 1u] <= x) {{", "        ++i;", "    }"] if nx > 2 else []),
                    *([f"    while (j + 2u < {ny}u && by[j + 1u] <= y) {{", "        ++j;", "    }"] if ny > 2 else []),
                    "    u = (x - bx[i]) / (bx[i + 1u] - bx[i]);",
                    "    z0 = tv[i][j] + u * (tv[i + 1u][j] - tv[i][j]);",
                    "    z1 = tv[i][j + 1u] + u * (tv[i + 1u][j + 1u] - tv[i][j + 1u]);",
                    "    return z0 + (y - by[j]) * (z1 - z0) / (by[j + 1u] - by[j]);"]
            self._define(_table_function("double", fn, [("double", "x"), ("double", "y")], body))
            return self.from_double(CCall(fn, call_args), out, at["rnd"], "saturate")
        if out.is_bool:
            raise CodegenError(f"{op.origin}: a lookup table with a boolean output is not printed as C")
        gx, xs, sx, clamp_x = self._grid(x, tbx, bx)
        gy, ys, sy, clamp_y = self._grid(y, tby, by)
        k = out.frac - tt.frac
        dxs = [gx[i + 1] - gx[i] for i in range(nx - 1)]
        dys = [gy[j + 1] - gy[j] for j in range(ny - 1)]
        num_max = max(dxs[i] * dys[j] * max(abs(tab[i][j]), abs(tab[i + 1][j]), abs(tab[i][j + 1]),
                                            abs(tab[i + 1][j + 1]))
                      for i in range(nx - 1) for j in range(ny - 1))
        den_max = max(dxs) * max(dys)
        big = max(num_max << max(k, 0), 2 * (den_max << max(-k, 0)), abs(out.min_stored), out.max_stored)
        try:
            ct = self._ctype(Interval(-big, big), headroom=1)
        except CodegenError:
            raise CodegenError(f"{op.origin}: the 2-D lookup's exact interpolation needs an intermediate of "
                               f"{big.bit_length() + 1} bits, more than 64 (fewer or closer breakpoints, or "
                               "a narrower table type, fit)") from None
        self._refuse_wide_lookup(op, ct, xs, ys)
        div, sat = f"mbd_div_{at['rnd']}_{_suffix(ct)}", f"mbd_sat_{_suffix(ct)}"
        self.helpers |= {div, sat}
        num = "num" if k == 0 else f"num * {int_literal(1 << k, ct)}" if k > 0 else "num"
        den = "dx * dy" if k >= 0 else f"dx * dy * {int_literal(1 << -k, ct)}"
        rows = ",\n        ".join("{" + ", ".join(int_literal(q, ct) for q in row) + "}" for row in tab)
        body = [f"    /* {origin}: bilinear interpolation, both inputs clamped, exact and rounded once "
                f"({at['rnd']}) to {out.name} */",
                f"    static const {xs} bx[{nx}] = {{{', '.join(int_literal(q, xs) for q in gx)}}};  "
                f"/* on a 2^-{max(x.type.frac if not x.type.is_bool else 0, tbx.frac)} grid */",
                f"    static const {ys} by[{ny}] = {{{', '.join(int_literal(q, ys) for q in gy)}}};  "
                f"/* on a 2^-{max(y.type.frac if not y.type.is_bool else 0, tby.frac)} grid */",
                f"    static const {ct} tv[{nx}][{ny}] = {{  /* {tt.name}, rows follow bx */",
                f"        {rows}",
                "    };",
                *self._clamped_input("x", xs, sx, clamp_x.format(a="bx")),
                *self._clamped_input("y", ys, sy, clamp_y.format(a="by")),
                "    unsigned i = 0u;",
                "    unsigned j = 0u;",
                f"    {ct} dx;",
                f"    {ct} dy;",
                f"    {ct} ex;",
                f"    {ct} ey;",
                f"    {ct} num;",
                *([f"    while (i + 2u < {nx}u && bx[i + 1u] <= xv) {{", "        ++i;", "    }"] if nx > 2 else []),
                *([f"    while (j + 2u < {ny}u && by[j + 1u] <= yv) {{", "        ++j;", "    }"] if ny > 2 else []),
                f"    dx = {_grid_difference('bx[i + 1u]', 'bx[i]', xs, ct)};",
                f"    dy = {_grid_difference('by[j + 1u]', 'by[j]', ys, ct)};",
                f"    ex = {_grid_difference('xv', 'bx[i]', xs, ct)};",
                f"    ey = {_grid_difference('yv', 'by[j]', ys, ct)};",
                "    /* the weights are >= 0 and sum to dx * dy: no partial sum exceeds dx * dy * max|t| */",
                "    num = (dx - ex) * (dy - ey) * tv[i][j] + ex * (dy - ey) * tv[i + 1u][j]",
                "        + (dx - ex) * ey * tv[i][j + 1u] + ex * ey * tv[i + 1u][j + 1u];",
                f"    return ({ctype(out)}){sat}({div}({num}, {den}), {int_literal(out.min_stored, ct)}, "
                f"{int_literal(out.max_stored, ct)});"]
        self._define(_table_function(ctype(out), fn, [(ctype(x.type), "x"), (ctype(y.type), "y")], body))
        return CCall(fn, call_args)

    def _lookup1d_wide_body(self, op: Op, b: Sequence[int], tab: Sequence[int], dt: Sequence[int], xs: str,
                            f: int, k: int, scale: str, clamp: str, div: str, sat: str) -> list[str]:
        """The body of a 1-D integer lookup whose exact interpolation needs more than 32 bits, on a
        profile without int64_t: the int64_t body's computation (numerator ``tv[i] * d + (xv -
        bp[i]) * dv[i]``, scaled by ``2^k``, one rounding division by the segment width ``d``,
        saturated) with every wide operation a wide helper and the table values and differences
        stored as ``mbd_wide`` words. The breakpoint grid ``xs`` is ``int32_t`` (a wider grid is
        refused by the caller)."""
        out = op.dst.type
        n = len(b)
        w = "mbd_wide_of_i32"
        self.helpers |= {w, "mbd_wide_add", "mbd_wide_sub", "mbd_wide_mul"}

        def words(v: int) -> str:
            u = v % (1 << 64)
            return "{" + int_literal(u >> 32, "uint32_t") + ", " + int_literal(u & 0xFFFFFFFF, "uint32_t") + "}"

        num = f"mbd_wide_add(mbd_wide_mul(tv[i], d), mbd_wide_mul(mbd_wide_sub({w}(xv), {w}(bp[i])), dv[i]))"
        if k > 0:
            self.helpers.add("mbd_wide_shl")
            q = f"{div}(mbd_wide_shl({num}, {k}u), d)"
        elif k == 0:
            q = f"{div}({num}, d)"
        else:
            self.helpers.add("mbd_wide_shl")
            q = f"{div}({num}, mbd_wide_shl(d, {-k}u))"
        sat_call = f"{sat}({q}, {expr_text(_wide_lit(out.min_stored))}, {expr_text(_wide_lit(out.max_stored))})"
        ct_out = ctype(out)
        if ct_out == "uint32_t":
            self.helpers.add("mbd_wide_lo")
            ret = f"mbd_wide_lo({sat_call})"
        else:
            self.helpers.add("mbd_wide_to_i32")
            ret = f"mbd_wide_to_i32({sat_call})" if ct_out == "int32_t" else f"({ct_out})mbd_wide_to_i32({sat_call})"
        return [f"    /* {c_comment(op.origin)}: linear interpolation, ends clamped, exact and rounded once "
                f"({op.attrs['rnd']}) to {out.name}; wide values in mbd_wide (no int64_t on this target) */",
                f"    static const {xs} bp[{n}] = {{{', '.join(int_literal(v, xs) for v in b)}}};  /* on a 2^-{f} grid */",
                f"    static const mbd_wide tv[{n}] = {{{', '.join(words(v) for v in tab)}}};  /* {op.attrs['table_type'].name} */",
                f"    static const mbd_wide dv[{n - 1}] = {{{', '.join(words(v) for v in dt)}}};",
                f"    const {xs} x0 = ({xs})x{scale};",
                f"    const {xs} xv = {clamp};",
                "    unsigned i = 0u;",
                "    mbd_wide d;",
                *([f"    while (i + 2u < {n}u && bp[i + 1u] <= xv) {{", "        ++i;", "    }"] if n > 2 else []),
                f"    d = mbd_wide_sub({w}(bp[i + 1u]), {w}(bp[i]));",
                f"    return {ret};"]

    @staticmethod
    def _refuse_wide_lookup(op: Op, *cts: str) -> None:
        """On a profile without int64_t, a 2-D lookup whose exact interpolation needs more than 32
        bits, and a 1-D one whose breakpoint grid does, are refused (only the 1-D body with
        32-bit breakpoints is printed through the wide helpers)."""
        if WIDE in cts:
            raise CodegenError(
                f"{op.origin}: this {op.kind}'s exact interpolation needs an intermediate of more than 32 bits, "
                "and the target profile has no int64_t (has_int64=False); 2-D tables, and 1-D tables whose "
                "breakpoint grid exceeds 32 bits, are not printed through the 32-bit wide helpers: use fewer "
                "or closer breakpoints or a narrower table, input or output type, or a profile with int64_t")

    @staticmethod
    def _clamped_input(v: str, ct: str, shift: int, clamp: str) -> list[str]:
        """``<v>g``: the input on the common grid; ``<v>v``: clamped to the breakpoints. (Not
        ``y0``: that is a POSIX <math.h> function.)"""
        scale = f" * {int_literal(1 << shift, ct)}" if shift else ""
        return [f"    const {ct} {v}g = ({ct}){v}{scale};",
                f"    const {ct} {v}v = {clamp.replace('x0', v + 'g')};"]

    def fixed_div(self, va: Var, vb: Var, out: DataType, rnd: str, ovf: str) -> CExpr:
        x, y = self.val(va), self.val(vb)
        if out.is_bool:
            return CTernary(CBinary("!=", y.expr, _ZERO), CParen(CBinary("!=", x.expr, _ZERO)),
                            CParen(CBinary(">", x.expr, _ZERO)))
        kk = (out.frac) + y.frac - x.frac
        num, den = (self.scale(x, kk), y) if kk >= 0 else (x, self.scale(y, -kk))
        big = max(abs(num.r.lo), abs(num.r.hi), 2 * max(abs(den.r.lo), abs(den.r.hi)))
        ct = self._ctype(Interval(-big, big), headroom=1)
        name = f"mbd_div_{rnd}_{_suffix(ct)}"
        self.helpers.add(name)
        q = _Int(CCall(name, (_cast(num, ct), _cast(den, ct))), Interval(-big, big), out.frac, ct)
        lo, hi = out.min_stored, out.max_stored
        positive = CBinary(">", x.expr, _ZERO)
        if x.r.lo >= 0 or lo == 0:   # the dividend cannot be negative, or the minimum is 0 anyway
            by_zero = CParen(CTernary(positive, lit(hi, out), lit(0, out)))
        else:
            by_zero = CParen(CTernary(positive, lit(hi, out),
                                      CParen(CTernary(CBinary("<", x.expr, _ZERO), lit(lo, out), lit(0, out)))))
        return CTernary(CBinary("==", y.expr, _ZERO), by_zero, self.requantize(q, out, rnd, ovf))

    # ----------------------------------------------------------------- floating point
    def to_double(self, v: Var) -> CExpr:
        """A double expression for the real value of ``v`` (exact for every type up to 32 bits),
        the same computation as ``fixpt._make_to_double``: ``q * 2^-F`` for fixed point.

        The expression is an operand: a name, a cast of a name, or parenthesized, so it can be
        placed next to any operator (``a / b`` of a fixed-point ``b`` must divide by the whole
        ``((double)b * 2^-F)``, not by ``(double)b`` and then multiply)."""
        name = self.name(v)
        t = v.type
        if t == DOUBLE:
            return name
        self.uses_float = True
        if t.is_bool:
            return CParen(CTernary(name, float_lit(1.0), float_lit(0.0)))
        if t.is_float or t.frac == 0:
            return CCast("double", name, wrap="never")
        return CParen(CBinary("*", CCast("double", name, wrap="never"), float_lit(2.0 ** -t.frac)))

    def from_double(self, e: CExpr, out: DataType, rnd: str, ovf: str) -> CExpr:
        """The stored value of ``out`` for the double expression ``e`` (fixpt.quantize)."""
        if out == DOUBLE:
            return e
        self.uses_float = True
        if out.is_float:
            return CCast("float", e, wrap="always")
        if out.is_bool:
            # nonzero and not NaN (R7, R11): `e != 0.0` would be true for NaN
            self.helpers.add("mbd_d2b")
            return CBinary("!=", CCall("mbd_d2b", (e,)), _ZERO)
        # the helper gets the fraction length, not e * 2^F: that product over- or underflows in
        # double where fixpt.quantize is exact (mbd_fixpt.h splits e into an integer mantissa)
        if abs(out.frac) > 16384:
            raise CodegenError(f"fraction length {out.frac} of {out.name} is beyond the runtime's 16384")
        ct = ctype(out)
        self.int64 = True   # the runtime's double -> fixed helpers compute in int64_t
        if ovf == "saturate":
            name = f"mbd_d2q_{rnd}"
            self.helpers.add(name)
            return CCast(ct, CCall(name, (e, _plain(out.frac), int_lit(out.min_stored, "int64_t"),
                                          int_lit(out.max_stored, "int64_t"))), wrap="never")
        name = f"mbd_d2q_wrap_{rnd}"
        self.helpers.add(name)
        return CCast(ct, CCall(name, (e, _plain(out.frac), _uint(out.word), _plain(1 if out.signed else 0))),
                     wrap="never")

    def float_op(self, op: Op) -> CExpr:
        k, d, a, at = str(getattr(op.kind, "value", op.kind)), op.dst, op.args, op.attrs
        self.uses_float = True
        x = [self.to_double(v) for v in a]
        e: CExpr
        if k == "convert":
            e = x[0]
        elif k in ("add", "sub", "mul", "div"):
            e = CBinary(dict(add="+", sub="-", mul="*", div="/")[k], x[0], x[1])
        elif k == "neg":
            e = CUnary("-", x[0])
        elif k == "abs":
            self.uses_math = True
            e = CCall("fabs", (x[0],))
        elif k in ("min", "max"):
            # the Python backend's rule: NaN if either operand is (the second if both are), else
            # the smaller (larger) one, the first on a tie (so min(-0.0, +0.0) is -0.0). The NaN
            # tests come first: clang 14
            # -O2 folds the equivalent "a <= b ? a : ((b <= a || b != b) ? b : a)" into a
            # compare-and-mask that loses the sign of a tied zero (a saturation of -0.0 at 0.0
            # gave +0.0; tests/sil/regressions/clang_negative_zero_saturation.json)
            c = "<=" if k == "min" else ">="
            e = CTernary(CBinary("!=", x[1], x[1]), x[1],
                         CParen(CTernary(CBinary("!=", x[0], x[0]), x[0],
                                         CParen(CTernary(CBinary(c, x[0], x[1]), x[0], x[1])))))
        elif k == "shift":
            # ldexp, not a multiplication by a literal 2^n: 2^n itself over- or underflows
            # for |n| > 1023, where ldexp(x, n) is still the one correctly rounded result
            self.uses_math = True
            e = CCall("ldexp", (x[0], _plain(at["n"])))
        else:
            raise CodegenError(f"{op.origin}: no C printing for floating IR op {k!r}")
        return self.from_double(e, d.type, at.get("rnd", "nearest"), at.get("ovf", "saturate"))


def _floating(op: Op) -> bool:
    """Whether ``op`` computes in floating point: its result or an operand is a float type."""
    return op.dst.type.is_float or any(v.type.is_float for v in op.args)


check_printer_complete(_Printer)


def _grid_difference(a: str, b: str, grid: str, ct: str) -> str:
    """``a - b`` of two values on a lookup's breakpoint grid (C type ``grid``), as ``ct``.

    The difference is a segment width or an input's offset into its segment, in ``[0, max
    width]``, which ``ct`` holds; the grid values themselves may not fit ``ct`` (an input finer
    than its breakpoints puts the grid beyond 2^31 while the widths stay small), so the
    subtraction is done in the wider of the two types and only its result narrowed."""
    wide = "int64_t" if "int64_t" in (grid, ct) else "int32_t"
    return f"({ct})(({wide}){a} - ({wide}){b})" if wide != ct else f"(({ct}){a} - ({ct}){b})"


# ----------------------------------------------------------------- statements of a step body
def block_comment(path: str, kind: str, ids: Sequence[str] = ()) -> CComment:
    """The comment naming the block whose statements follow, ``/* <path>[ (update)][ [IDs]] */``,
    tracing it (:class:`codegen.cast.Trace`: the path as printed, ``kind`` ``"output"`` or
    ``"update"``, the requirement IDs)."""
    label = c_comment(path)
    ids = requirement_ids(ids, path) if ids else ()
    return CComment(f"{label}{' (update)' if kind == 'update' else ''}{requirement_tag(ids)}",
                    Trace(label, kind, tuple(ids)))


def _member(path: str, comp_path: str) -> str:
    rel = path[len(comp_path) + 1:] if path.startswith(comp_path + "/") else path
    return rel.replace("/", "_")


def _covers(key: str, path: str, prefix: str) -> bool:
    """Whether the trace key ``key`` covers ``path``: equal to it or a parent of it, the key read
    either inside the component (``cruise_ctrl/pi``) or as the model's full path."""
    rel = path[len(prefix):] if prefix and path.startswith(prefix) else path
    return any(p == key or p.startswith(key + "/") for p in (rel, path))


def trace_requirements(block_paths: Sequence[str], comp_path: str,
                       traces: "Mapping[str, Sequence[str]] | None") -> dict[str, tuple[str, ...]]:
    """The requirement IDs of a component and of each of its blocks, from ``traces`` (path ->
    requirement IDs).

    Keys are paths inside the component, starting with its name, as in the model hash
    (``cruise_ctrl``, ``cruise_ctrl/pi``); when the component is placed inside a larger model
    (``cruise/cruise_ctrl``) its full paths are accepted too; leading and trailing ``/`` are
    ignored. A key *covers* a path when it is that path or a parent of it below the component:
    ``cruise_ctrl/pi`` covers ``cruise_ctrl/pi`` and ``cruise_ctrl/pi/xi``, not
    ``cruise_ctrl/pid``. The component's own key covers the component only: a requirement on the
    whole component (its resources, its equivalence with the model) is printed once, in the file
    headers, not on every block, where it would bury the requirements the block implements. The
    IDs of a path are those of every key covering it, deduplicated and sorted
    (:func:`codegen.names.requirement_ids`, which refuses an ID that could not be printed safely).

    The result maps ``comp_path`` (the IDs of the component's own key: its file headers) and
    every path of ``block_paths`` some key covers (its comments) to its IDs. Keys covering nothing
    here (another component's blocks, a misspelt path, a path inside a block) are ignored:
    checking them is the requirements loader's job.
    """
    if not traces:
        return {}
    prefix = comp_path.rsplit("/", 1)[0] + "/" if "/" in comp_path else ""
    keys: list[tuple[str, Any]] = []
    for key, ids in sorted(traces.items(), key=lambda kv: str(kv[0])):
        if not isinstance(key, str) or not key.strip("/"):
            raise CodegenError(f"requirement trace key {key!r} is not a block path")
        keys.append((key.strip("/"), ids))
    out: dict[str, tuple[str, ...]] = {}
    for path in [comp_path, *block_paths]:
        if path in out:
            continue
        found = [i for key, ids in keys
                 if _covers(key, path, prefix) and (path == comp_path or not _covers(key, comp_path, prefix))
                 for i in requirement_ids(ids, key)]
        if found:
            out[path] = requirement_ids(found, path)
    return out


def refuse_simulation_time(p: Program) -> None:
    """Raise :class:`CodegenError` naming every block of ``p`` that reads the simulation time
    (the IR's ``time`` op: the ``Step``, ``Ramp``, ``Sine``, ``Pulse`` and ``PiecewiseLinear``
    sources, among others). An ECU has no simulation clock, so such a component has no C
    meaning; a time base inside the component is a tick counter at its rate (a ``UnitDelay``
    fed back through a ``Sum`` with a ``Constant`` increment), which simulates and prints alike.
    Called by :func:`print_component` before it prints anything."""
    paths = sorted({code.path for code in p.blocks
                    for op in code.output_ops + code.update_ops + code.derivative_ops if op.kind == "time"})
    if paths:
        raise CodegenError(
            f"{', '.join(paths)}: a component cannot read the simulation time in C (the ECU has no "
            "simulation clock); count the component's ticks instead, e.g. a UnitDelay fed back through "
            "a Sum with a Constant increment at the component's rate, or move the time source outside "
            "the component and give the component an inport")


def print_component(p: Program, profile: Any = None, comp_path: str | None = None,
                    name: str | None = None, *,
                    traces: "Mapping[str, Sequence[str]] | None" = None) -> ComponentCode:
    """Print a component's program (``mbd.compiler.component_interface(comp).program``) as C.

    The code is the same for every target profile: every operation names its C types explicitly
    (so the width of ``int`` never matters) and the one target-dependent choice, whether ``>>`` is
    arithmetic, is made by the runtime header from the ECU's ``mbd_target.h``. ``profile`` is read
    for one thing: with ``has_int64=False`` an intermediate beyond 32 bits is a ``mbd_wide`` (two
    ``uint32_t`` words) computed by the runtime's wide helpers, exactly as the int64_t code computes
    it, so the code has no 64-bit type; floating-point ops and lookup tables needing more than 32
    bits are refused for such a profile (:class:`CodegenError` naming the block).

    ``traces`` maps block paths (or the component's path) to requirement IDs
    (:func:`trace_requirements` says which key covers which block). With it, each block's comment
    in the step bodies ends in its IDs, ``/* cruise_ctrl/pi [CC-SW-002, CC-UNIT-001] */``, the
    component's own IDs go into the file headers (``Requirements of cruise_ctrl: CC-SYS-001.``) and
    :attr:`ComponentCode.requirements` holds the IDs per block path and for the component; without
    it (or with no key covering this component) the output is exactly what it is without traces.
    Traces are not part of the model: they do not change the model hash."""
    refuse_simulation_time(p)
    check_supported(p, C_COMPONENT_OPS, "C component printer")
    comp_path = comp_path or (p.components[0] if p.components else p.name)
    requirements = trace_requirements([b.path for b in p.blocks], comp_path, traces)
    cname = c_identifier(name or p.name)
    # ---- struct members
    in_names, out_names, st_names, cal_names = (NameTable() for _ in range(4))
    local_names = NameTable(reserved=("s", "cal", "in", "out"))
    names: dict[int, CExpr] = {}
    inputs = []
    input_member: dict[str, str] = {}
    for port, v, unit in p.inputs:
        m = input_member[port] = in_names.add(c_identifier(port))
        names[v.id] = CMember("in", m)
        inputs.append(CField(m, ctype(v.type), c_comment(f"{port}: {scaling(v.type)}{', ' + unit if unit else ''}"),
                             model_name=port, type_name=v.type.name, frac=v.type.frac, unit=unit))
    states = []
    state_names: dict[int, CMember] = {}
    for s in p.states:
        if s.kind != "discrete":
            raise CodegenError(f"{s.origin}: a component cannot have continuous state {s.name!r}")
        m = st_names.add(c_identifier(f"{_member(s.origin, comp_path)}_{s.name}"))
        state_names[s.id] = CMember("s", m)
        states.append(CField(m, ctype(s.type), c_comment(f"{s.origin} state {s.name}: {scaling(s.type)}"),
                             init=literal(s.init, s.type), model_name=f"{s.origin}/{s.name}",
                             type_name=s.type.name, frac=s.type.frac if s.type.is_fixed else 0))
    calibrations = []
    param_member: dict[str, str] = {}
    for prm in p.params:
        m = param_member[prm.name] = cal_names.add(c_identifier(prm.name.replace("/", "_")))
        t = prm.type
        calibrations.append(CField(
            m, ctype(t), c_comment(f"{prm.name} = {prm.value!r}{' ' + prm.unit if prm.unit else ''}: stored "
                                   f"{prm.stored!r} in {scaling(t)}"),
            init=literal(prm.stored, t), model_name=prm.name, type_name=t.name,
            frac=t.frac if t.is_fixed else 0, unit=prm.unit, value=prm.value))
    out_fields = _outputs(p)
    pr = _Printer(names, cname, wide=not getattr(profile, "has_int64", True))
    # every scheduling fact (rates, held values, commits and their snapshots) is the tick plan's
    plan = tick_plan(p)
    # ---- locals: one const per op result, named after block and hint
    for code in p.blocks:
        leaf = code.path.rsplit("/", 1)[-1]
        for op in code.output_ops + code.update_ops:
            if op.dst is None:
                continue
            if op.kind == "param":
                names[op.dst.id] = CMember("cal", param_member[op.attrs["param"].name])
            elif op.kind == "state":
                names[op.dst.id] = state_names[op.attrs["state"].id]
            elif op.kind == "input":
                names[op.dst.id] = CMember("in", input_member[op.attrs["port"]])
            else:
                names[op.dst.id] = CIdent(local_names.add(c_identifier(f"{leaf}_{op.dst.hint or 'v'}")))
    # values used by another rate than the one computing them are held in the state struct
    held: dict[int, CMember] = {}
    for v in plan.held:
        own = expr_text(names[v.id])
        held[v.id] = CMember("s", st_names.add(c_identifier(f"held_{own}")))
        states.append(CField(held[v.id].member, ctype(v.type), c_comment(f"held between rates: {own}, {scaling(v.type)}"),
                             init=literal(0 if not v.type.is_float else 0.0, v.type),
                             type_name=v.type.name, frac=v.type.frac if v.type.is_fixed else 0))
    own_names = {v.id: names[v.id] for v in plan.held}
    out_member = {port: f.name for (port, _, _), f in zip(p.outputs, out_fields)}
    rates = []
    for ri, rate in enumerate(p.rates):
        # the printer reads ``names``: at this rate, a value held for it is read from its copy
        for v in plan.held:
            names[v.id] = held[v.id] if plan.reads_held(v, Rate.discrete(ri)) else own_names[v.id]
        body: list[CStmt] = []
        for step in plan.outputs_of_rate(ri):
            stmts: list[CStmt] = []
            for op in step.ops:
                if op.dst is None:
                    continue
                # a state, calibration or input is read in place (a struct member); every other
                # value is a local of its own
                in_place = op.kind in ("param", "state", "input")
                if not in_place:
                    stmts.append(_decl(pr, op, names))
                if op.dst.id in held:
                    # copied for the other rates (a calibration is held when its block's rate has
                    # an offset: 0 elsewhere until that rate's first hit; an input never is)
                    stmts.append(CAssign(held[op.dst.id], names[op.dst.id],
                                         note="held for another rate" if in_place else ""))
            if stmts:
                body.append(block_comment(step.path, "output", requirements.get(step.path, ())))
                body.extend(stmts)
        for port, v in plan.rate_outputs[ri]:
            body.append(CAssign(CMember("out", out_member[port]), names[v.id]))
        group = plan.update_group(ri)
        if group is not None:
            for step in group.steps:
                stmts = [_decl(pr, op, names) for op in step.ops
                         if op.dst is not None and op.kind not in ("param", "state", "input")]
                if stmts:
                    body.append(block_comment(step.path, "update", requirements.get(step.path, ())))
                    body.extend(stmts)
            if group.commits:
                body.append(CComment("state updates take effect together, after every output of the step"))
                # C reads a state in place: a commit of a value another commit overwrites reads a
                # copy taken before the first write
                snapshot: dict[int, CIdent] = {}
                for st in group.snapshots:
                    member = state_names[st.id]
                    snapshot[st.id] = CIdent(local_names.add("old_" + member.member))
                    body.append(CDecl(ctype(st.type), snapshot[st.id].name, member, type=st.type))
                for cm in group.commits:
                    value = snapshot[cm.snapshot.id] if cm.snapshot is not None else names[cm.value.id]
                    body.append(CAssign(state_names[cm.state.id], value))
        ms = rate.period * 1000
        suffix = f"{ms:g}ms".replace(".", "p") if ms >= 1 else f"{rate.period * 1e6:g}us".replace(".", "p")
        if rate.offset:
            suffix += f"_o{rate.offset * 1000:g}ms".replace(".", "p")
        rates.append(CRate(suffix, rate.period, rate.offset, 0, tuple(body)))
    if pr.wide:
        # the conversions into and out of mbd_wide that the bodies call (printed by _cast, which
        # notes no helper)
        called = {e.func for r in rates for st in r.body for x in stmt_exprs(st) for e in walk(x)
                  if isinstance(e, CCall)}
        pr.helpers.update(called & set(_WIDE_HELPERS))
    return ComponentCode(cname, comp_path, tuple(inputs), tuple(out_fields), tuple(states),
                         tuple(calibrations), tuple(rates), frozenset(pr.helpers), tuple(pr.tables),
                         pr.uses_float, pr.uses_math, requirements)


def _decl(pr: "_Printer", op: Op, names: Mapping[int, CExpr]) -> CDecl:
    """``const <ctype> <name> = <value>;  /* note */``: the op's result as a local. For a profile
    without int64_t (``pr.wide``: the printer computes wide integers with the 32-bit wide
    helpers), a floating-point op is refused: the runtime's double -> fixed helpers compute in
    int64_t (and a 32-bit-only MCU's double is rarely binary64)."""
    name = names[op.dst.id]
    assert isinstance(name, CIdent)
    pr.int64 = False
    if pr.wide and _floating(op):
        raise CodegenError(
            f"{op.origin}: this {op.kind} -> {op.dst.type.name} computes in floating point, and the target profile "
            "has no int64_t (has_int64=False), which the runtime's double -> fixed helpers need: give the block "
            "fixed-point types, or generate for a profile with int64_t")
    value = _node(pr, op)
    if pr.int64 and pr.wide:   # not reached by the integer ops, which print wide helpers instead
        raise CodegenError(
            f"{op.origin}: this {op.kind} -> {op.dst.type.name} needs a 64-bit integer in C, and the target profile "
            "has none (has_int64=False): give the block narrower types, or generate for a profile with int64_t")
    return CDecl(ctype(op.dst.type), name.name, value, type=op.dst.type, note=_note(op))


def _node(pr: "_Printer", op: Op) -> CExpr:
    """``pr.node(op)``, with the block path in any error."""
    try:
        return pr.node(op)
    except CodegenError as e:
        msg = str(e)
        raise CodegenError(msg if msg.startswith(op.origin + ":") else f"{op.origin}: {msg}") from None


def _note(op: Op) -> str:
    """The text of a trailing comment: what the statement computes, its type and its
    rounding/overflow ("" for none)."""
    t = op.dst.type
    if op.kind == "const":
        v = op.attrs["value"]
        real = v * 2.0 ** -t.frac if t.is_fixed else v
        return f"{real!r} in {t.name}" if t.is_fixed else ""
    if op.kind == "convert" and op.args[0].type == t:
        return f"copy ({t.name})"
    modes = ", ".join(op.attrs[m] for m in ("rnd", "ovf") if m in op.attrs) if t.is_fixed else ""
    modes = f", {modes}" if modes else ""
    return f"{op.kind} -> {t.name}{modes}"


def _outputs(p: Program) -> list[CField]:
    out_names = NameTable()
    fields = []
    for port, v, unit in p.outputs:
        m = out_names.add(c_identifier(port))
        fields.append(CField(m, ctype(v.type), c_comment(f"{port}: {scaling(v.type)}{', ' + unit if unit else ''}"),
                             model_name=port, type_name=v.type.name, frac=v.type.frac, unit=unit))
    return fields
