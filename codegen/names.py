"""Names and comments from the model made safe for C.

Nothing a model file contains may reach the generated C as anything but an identifier this module
produced or text inside a comment this module cleaned:

* :func:`c_identifier` turns any string into a valid, non-reserved C99/C11 identifier (ASCII
  letters, digits and ``_``; never a keyword, never a name the standard headers we include
  define, never reserved by the standard, never in the runtime's ``mbd_`` namespace);
* :class:`NameTable` makes identifiers unique within one scope, deterministically;
* :func:`c_comment` turns any string into text that cannot end, nest or splice a ``/* ... */``;
* :func:`requirement_ids` checks requirement IDs (from the user's requirement files) before they
  are printed into comments, and :func:`requirement_tag` is how a comment shows them.

Both are pure functions of their input: the same model gives the same names on every run.
"""
from __future__ import annotations

import hashlib
import re
import unicodedata
from typing import Iterable

from mbd.errors import CodegenError

#: C99 and C11 keywords, and the C23 ones (an identifier must stay valid under newer compilers)
C_KEYWORDS = frozenset("""
    auto break case char const continue default do double else enum extern float for goto if inline
    int long register restrict return short signed sizeof static struct switch typedef union unsigned
    void volatile while _Bool _Complex _Imaginary _Alignas _Alignof _Atomic _Generic _Noreturn
    _Static_assert _Thread_local
    alignas alignof bool constexpr false nullptr static_assert thread_local true typeof typeof_unqual
    _BitInt _Decimal32 _Decimal64 _Decimal128
    asm
""".split())

#: names the headers generated code includes (<stdint.h>, <stdbool.h>, <limits.h>, <math.h>,
#: <stddef.h>, <stdio.h> in the example main) define as macros, types or functions, and ``main``
_STD_NAMES = frozenset("""
    NULL offsetof size_t ptrdiff_t wchar_t max_align_t main errno assert
    int8_t int16_t int32_t int64_t uint8_t uint16_t uint32_t uint64_t intptr_t uintptr_t intmax_t uintmax_t
    INT8_MIN INT16_MIN INT32_MIN INT64_MIN INT8_MAX INT16_MAX INT32_MAX INT64_MAX UINT8_MAX UINT16_MAX
    UINT32_MAX UINT64_MAX INTMAX_MIN INTMAX_MAX UINTMAX_MAX INTPTR_MIN INTPTR_MAX UINTPTR_MAX SIZE_MAX
    PTRDIFF_MIN PTRDIFF_MAX WCHAR_MIN WCHAR_MAX WINT_MIN WINT_MAX SIG_ATOMIC_MIN SIG_ATOMIC_MAX
    INT8_C INT16_C INT32_C INT64_C UINT8_C UINT16_C UINT32_C UINT64_C INTMAX_C UINTMAX_C
    int_least8_t int_least16_t int_least32_t int_least64_t uint_least8_t uint_least16_t uint_least32_t
    uint_least64_t int_fast8_t int_fast16_t int_fast32_t int_fast64_t uint_fast8_t uint_fast16_t
    uint_fast32_t uint_fast64_t
    INT_LEAST8_MIN INT_LEAST16_MIN INT_LEAST32_MIN INT_LEAST64_MIN INT_LEAST8_MAX INT_LEAST16_MAX
    INT_LEAST32_MAX INT_LEAST64_MAX UINT_LEAST8_MAX UINT_LEAST16_MAX UINT_LEAST32_MAX UINT_LEAST64_MAX
    INT_FAST8_MIN INT_FAST16_MIN INT_FAST32_MIN INT_FAST64_MIN INT_FAST8_MAX INT_FAST16_MAX
    INT_FAST32_MAX INT_FAST64_MAX UINT_FAST8_MAX UINT_FAST16_MAX UINT_FAST32_MAX UINT_FAST64_MAX
    __bool_true_false_are_defined
    CHAR_BIT SCHAR_MIN SCHAR_MAX UCHAR_MAX CHAR_MIN CHAR_MAX MB_LEN_MAX SHRT_MIN SHRT_MAX USHRT_MAX
    INT_MIN INT_MAX UINT_MAX LONG_MIN LONG_MAX ULONG_MAX LLONG_MIN LLONG_MAX ULLONG_MAX
    HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO
    FP_FAST_FMA FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO MATH_ERREXCEPT math_errhandling float_t double_t
    fpclassify isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless islessequal
    islessgreater isunordered
    acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp ilogb ldexp
    log log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil
    floor nearbyint rint lrint llrint round lround llround trunc fmod remainder remquo copysign nan
    nextafter nexttoward fdim fmax fmin fma
    printf fprintf sprintf snprintf puts putchar FILE EOF stdin stdout stderr
""".split())

RESERVED_NAMES = C_KEYWORDS | _STD_NAMES

#: the runtime's namespace (``mbd_fixpt.h`` helpers, ``MBD_`` macros): model names stay out of it
RUNTIME_PREFIX = "mbd_"

#: C99 5.2.4.1 guarantees 63 significant initial characters in an internal identifier
MAX_IDENTIFIER_LENGTH = 63

#: what a name that cannot stand alone (leading digit, runtime prefix) is prefixed with
_PREFIX = "n_"

# characters outside ASCII that have an obvious spelling (units and math in descriptions)
_SPELLED = {
    "\u00b0": "deg", "\u00b5": "u", "\u03bc": "u", "\u2126": "Ohm", "\u03a9": "Ohm", "\u00d7": "x",
    "\u00b7": ".", "\u2212": "-", "\u2013": "-", "\u2014": "-", "\u2018": "'", "\u2019": "'",
    "\u201c": '"', "\u201d": '"', "\u2264": "<=", "\u2265": ">=", "\u2260": "!=", "\u00b1": "+/-",
    "\u2192": "->", "\u2190": "<-", "\u221e": "inf", "\u00df": "ss", "\u00e6": "ae", "\u00c6": "AE",
    "\u00f8": "o", "\u00d8": "O", "\u0153": "oe", "\u0152": "OE", "\u0142": "l", "\u0141": "L",
    "\u00a0": " ", "\u2026": "...",
}


def _ascii_fold(text: str, unknown) -> str:
    """``text`` in ASCII: accents dropped (NFKD), Greek letters spelled out, known symbols spelled,
    and any other character replaced by ``unknown(ch)``."""
    out: list[str] = []
    for ch in text:
        if ch.isascii():
            out.append(ch)
            continue
        if unicodedata.combining(ch):  # an accent written as its own code point
            continue
        if ch in _SPELLED:
            out.append(_SPELLED[ch])
            continue
        decomposed = "".join(c for c in unicodedata.normalize("NFKD", ch) if not unicodedata.combining(c))
        if decomposed and decomposed.isascii():
            out.append(decomposed)
            continue
        name = unicodedata.name(ch, "")
        for prefix, case in (("GREEK SMALL LETTER ", str.lower), ("GREEK CAPITAL LETTER ", str.capitalize)):
            if name.startswith(prefix) and name[len(prefix):].isalpha():
                out.append(case(name[len(prefix):]))
                break
        else:
            out.append(unknown(ch))
    return "".join(out)


def is_c_identifier(name: str) -> bool:
    """True if ``name`` is a syntactically valid C identifier in the basic character set."""
    return isinstance(name, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name) is not None


def is_safe_identifier(name: str) -> bool:
    """True if ``name`` is what :func:`c_identifier` could have produced: valid, not a keyword or
    standard name, not reserved (no leading ``_``, no ``__``), outside the ``mbd_`` namespace."""
    return (is_c_identifier(name) and name not in RESERVED_NAMES and not name.startswith("_")
            and "__" not in name and not name.lower().startswith(RUNTIME_PREFIX)
            and len(name) <= MAX_IDENTIFIER_LENGTH)


def _shorten(ident: str, original: str, max_len: int) -> str:
    """Cut ``ident`` to ``max_len`` keeping it distinct: a prefix plus 8 hex digits of a hash of
    the original string (two long names sharing a prefix stay different)."""
    digest = hashlib.sha256(original.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    head = ident[: max_len - len(digest) - 1].rstrip("_")
    return f"{head}_{digest}"


def c_identifier(name: object, max_len: int = MAX_IDENTIFIER_LENGTH) -> str:
    """A valid, non-reserved C identifier for any string (deterministic, idempotent).

    Non-ASCII letters are transliterated (``é`` -> ``e``, ``θ`` -> ``theta``) or spelled as
    ``uXXXX``; every other character outside ``[A-Za-z0-9_]`` becomes ``_``; runs of ``_`` collapse
    and leading/trailing ``_`` go (so no reserved ``_X`` or ``__x``). An empty result is
    ``unnamed``; a leading digit or the runtime prefix ``mbd_`` gets the prefix ``n_``; a keyword
    or standard name gets a trailing ``_`` (``int`` -> ``int_``). Names longer than ``max_len`` are
    cut and end in a hash of the original.
    """
    if max_len < 16:
        raise ValueError("max_len must leave room for a readable prefix and a hash (>= 16)")
    text = "" if name is None else str(name)
    folded = _ascii_fold(text, lambda ch: f"_u{ord(ch):04x}_")
    ident = re.sub(r"[^A-Za-z0-9_]", "_", folded)
    ident = re.sub(r"_+", "_", ident).strip("_")
    if not ident:
        ident = "unnamed"
    if ident[0].isdigit() or ident.lower().startswith(RUNTIME_PREFIX) or ident.lower() == "mbd":
        ident = _PREFIX + ident
    if ident in RESERVED_NAMES:
        ident += "_"
    if len(ident) > max_len:
        ident = _shorten(ident, text, max_len)
    return ident


class NameTable:
    """Unique C identifiers within one scope.

    ``add(name)`` sanitizes ``name`` and returns it, or, if that identifier is taken in this scope,
    the first free of ``<ident>_2``, ``<ident>_3``, ... Results depend only on the order of the
    calls, so a model generates the same names on every run. ``reserved`` are identifiers the scope
    already uses (a step function's parameters, say). With ``case_insensitive`` two names that
    differ only in case clash (use it for names that become file names or header guards).
    """

    def __init__(self, reserved: "tuple[str, ...] | list[str] | set[str] | frozenset[str]" = (),
                 case_insensitive: bool = False, max_len: int = MAX_IDENTIFIER_LENGTH):
        self._fold = (lambda s: s.lower()) if case_insensitive else (lambda s: s)
        self._max_len = max_len
        self._taken: set[str] = {self._fold(r) for r in reserved}
        self._names: list[str] = []

    def __contains__(self, ident: str) -> bool:
        return self._fold(ident) in self._taken

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def add(self, name: object) -> str:
        base = c_identifier(name, self._max_len)
        ident, n = base, 1
        while self._fold(ident) in self._taken:
            n += 1
            suffix = f"_{n}"
            head = base if len(base) + len(suffix) <= self._max_len else base[: self._max_len - len(suffix)]
            ident = head.rstrip("_") + suffix  # "int_" + "_2" would hold a reserved "__"
        self._taken.add(self._fold(ident))
        self._names.append(ident)
        return ident


def c_comment(text: object) -> str:
    """``text`` made safe to place between ``/*`` and ``*/`` (deterministic, idempotent).

    The result is printable ASCII on one line (control characters and newlines become spaces,
    whitespace runs collapse; non-ASCII is transliterated or spelled ``U+XXXX``); it contains no
    ``*/`` or ``/*`` (split as ``* /`` and ``/ *``), no ``??`` (which could start a trigraph such as
    ``??/``, a backslash), and no backslash (it becomes ``/``: a backslash at a line end splices
    lines before comments are removed).
    """
    s = "" if text is None else str(text)
    s = _ascii_fold(s, lambda ch: f"U+{ord(ch):04X}")
    s = "".join(ch if " " <= ch <= "~" else " " for ch in s)
    s = s.replace("\\", "/")
    s = re.sub(r" +", " ", s).strip()
    previous = None
    while previous != s:
        previous = s
        s = s.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")
    return s


#: what a requirement ID may consist of: it is printed into comments of the generated C, so nothing
#: that could end a comment, start a trigraph or splice a line can get in
REQUIREMENT_ID_RE = re.compile(r"[A-Za-z0-9_.-]+")


def requirement_ids(ids: object, what: str = "") -> tuple[str, ...]:
    """Requirement IDs as printed in the generated C: each checked against ``[A-Za-z0-9_.-]+``
    (anything else is a :class:`CodegenError` naming the ID: IDs come from user files and are
    refused, not rewritten, so a report and the C never disagree), deduplicated and sorted as
    strings. ``ids`` is a sequence of strings (a bare string is refused: it is not a list of IDs);
    ``what`` (a block path) goes into the error message."""
    where = f"{what}: " if what else ""
    if isinstance(ids, (str, bytes)) or not isinstance(ids, Iterable):
        raise CodegenError(f"{where}requirement IDs must be a sequence of strings, got {ids!r}")
    out = set()
    for i in ids:
        if not isinstance(i, str) or not REQUIREMENT_ID_RE.fullmatch(i):
            raise CodegenError(f"{where}requirement ID {i!r} may contain only ASCII letters, digits, '_', '.' "
                               "and '-' (it is printed into the generated C)")
        out.add(c_comment(i))  # the identity for these characters: a second line of defence
    return tuple(sorted(out))


def requirement_tag(ids: "tuple[str, ...] | list[str]") -> str:
    """`` [CC-SW-002, CC-UNIT-001]``: how a comment of the generated C lists requirement IDs
    (empty without IDs, so code without traces is unchanged)."""
    return f" [{', '.join(requirement_ids(ids))}]" if ids else ""
