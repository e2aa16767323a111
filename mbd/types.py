"""Data types, named as Simulink names them.

A fixed-point type is a signedness, a word length and a fraction length: the real value of a stored
integer ``q`` is ``q * 2**-frac``. ``frac`` may be negative (``sfix16_E2`` has a resolution of 4).
Integer types are fixed-point types with ``frac == 0`` and a standard word length, and print as
``int16``, ``uint8``, ... Floating types are ``double`` (binary64) and ``single`` (binary32);
``boolean`` holds 0 or 1.

Names:
    ``double``, ``single``, ``boolean``,
    ``int8`` ``int16`` ``int32`` ``uint8`` ``uint16`` ``uint32``,
    ``sfixW_EnF`` / ``ufixW_EnF`` (fraction length F), ``sfixW_EF`` / ``ufixW_EF`` (fraction length -F),
    ``sfixW`` / ``ufixW`` (fraction length 0).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from mbd.errors import DataTypeError

Kind = Literal["float", "fixed", "bool"]

MAX_WORD_LENGTH = 32
_STANDARD_INT_WORDS = (8, 16, 32)

#: The fraction lengths F for which the real value ``q * 2**-F`` of **every** stored value ``q``
#: of up to 32 bits is a finite binary64 number, exactly (docs/fixed-point.md R1):
#: ``F <= 1074`` because ``1 * 2**-F`` must be a multiple of the smallest subnormal ``2**-1074``
#: (then every ``q * 2**-F``, at most 32 significant bits, is exact, subnormal or not);
#: ``F >= -992`` because the largest magnitude, ``(2**32 - 1) * 2**-F``, must not exceed the
#: largest double ``(2**53 - 1) * 2**971``: ``(2**32 - 1) * 2**992 = (2**53 - 2**21) * 2**971``
#: does, ``(2**32 - 1) * 2**993 > 2**1024`` does not.
MIN_FRACTION_LENGTH = -992
MAX_FRACTION_LENGTH = 1074


@dataclass(frozen=True, order=True)
class DataType:
    """A signal or parameter data type. Build one with :func:`parse_type` or the module constants."""

    kind: Kind
    signed: bool
    word: int
    frac: int = 0

    def __post_init__(self) -> None:
        if self.kind == "fixed" and not 1 <= self.word <= MAX_WORD_LENGTH:
            raise DataTypeError(f"word length {self.word} out of range 1..{MAX_WORD_LENGTH}")
        if self.kind == "fixed" and self.signed and self.word < 2:
            raise DataTypeError("a signed fixed-point type needs at least 2 bits")
        if self.kind == "fixed" and not MIN_FRACTION_LENGTH <= self.frac <= MAX_FRACTION_LENGTH:
            bound = MAX_FRACTION_LENGTH if self.frac > 0 else MIN_FRACTION_LENGTH
            raise DataTypeError(
                f"{self.name}: fraction length {self.frac} is beyond {bound}; the fraction length must "
                f"lie in {MIN_FRACTION_LENGTH}..{MAX_FRACTION_LENGTH}, where every stored value of up to "
                f"{MAX_WORD_LENGTH} bits times 2**-F is exact in double")

    # ----------------------------------------------------------------- classification
    @property
    def is_float(self) -> bool:
        return self.kind == "float"

    @property
    def is_fixed(self) -> bool:
        """True for fixed-point and integer types (stored as integers)."""
        return self.kind == "fixed"

    @property
    def is_bool(self) -> bool:
        return self.kind == "bool"

    @property
    def is_integer(self) -> bool:
        """True when values are stored as Python ints: fixed point, integers and boolean."""
        return self.kind != "float"

    # ----------------------------------------------------------------- range and resolution
    @property
    def min_stored(self) -> int:
        if self.kind == "bool":
            return 0
        self._require_integer("min_stored")
        return -(1 << (self.word - 1)) if self.signed else 0

    @property
    def max_stored(self) -> int:
        if self.kind == "bool":
            return 1
        self._require_integer("max_stored")
        return (1 << (self.word - 1)) - 1 if self.signed else (1 << self.word) - 1

    @property
    def eps(self) -> float:
        """Resolution: the real value of one least significant bit (machine epsilon for floats)."""
        if self.kind == "float":
            return 2.0**-52 if self.word == 64 else 2.0**-23
        return 2.0 ** -self.frac

    @property
    def min_real(self) -> float:
        if self.kind == "float":
            return -self.max_real
        return self.min_stored * 2.0 ** -self.frac

    @property
    def max_real(self) -> float:
        if self.kind == "float":
            return 1.7976931348623157e308 if self.word == 64 else 3.4028234663852886e38
        return self.max_stored * 2.0 ** -self.frac

    def _require_integer(self, what: str) -> None:
        if self.kind == "float":
            raise DataTypeError(f"{what} is not defined for floating type {self.name}")

    # ----------------------------------------------------------------- naming
    @property
    def name(self) -> str:
        if self.kind == "float":
            return "double" if self.word == 64 else "single"
        if self.kind == "bool":
            return "boolean"
        if self.frac == 0 and self.word in _STANDARD_INT_WORDS:
            return f"{'' if self.signed else 'u'}int{self.word}"
        prefix = "sfix" if self.signed else "ufix"
        if self.frac == 0:
            return f"{prefix}{self.word}"
        if self.frac > 0:
            return f"{prefix}{self.word}_En{self.frac}"
        return f"{prefix}{self.word}_E{-self.frac}"

    def __str__(self) -> str:
        return self.name

    def __repr__(self) -> str:
        return f"DataType({self.name})"


DOUBLE = DataType("float", True, 64)
SINGLE = DataType("float", True, 32)
BOOLEAN = DataType("bool", False, 1)
INT8 = DataType("fixed", True, 8)
INT16 = DataType("fixed", True, 16)
INT32 = DataType("fixed", True, 32)
UINT8 = DataType("fixed", False, 8)
UINT16 = DataType("fixed", False, 16)
UINT32 = DataType("fixed", False, 32)

_NAMED = {t.name: t for t in (DOUBLE, SINGLE, BOOLEAN, INT8, INT16, INT32, UINT8, UINT16, UINT32)}
_FIX_RE = re.compile(r"^(s|u)fix(\d+)(?:_E(n?)(\d+))?$")


def fixdt(signed: bool, word: int, frac: int) -> DataType:
    """The fixed-point type with the given signedness, word length and fraction length.

    The word length must lie in 1..32 (2..32 signed) and the fraction length in
    ``MIN_FRACTION_LENGTH..MAX_FRACTION_LENGTH`` (-992..1074); otherwise DataTypeError."""
    return DataType("fixed", bool(signed), int(word), int(frac))


def parse_type(name: "str | DataType") -> DataType:
    """Parse a type name such as ``sfix16_En8``; a :class:`DataType` passes through unchanged.

    An unknown name, a word length out of range or a fraction length outside
    ``MIN_FRACTION_LENGTH..MAX_FRACTION_LENGTH`` raises DataTypeError naming the type string
    (``data type 'sfix99_En3': word length 99 out of range 1..32``); the callers that know the
    place (a port, a block parameter) add its block path and field."""
    if isinstance(name, DataType):
        return name
    if not isinstance(name, str):
        raise DataTypeError(f"expected a data type name, got {name!r}")
    key = name.strip()
    if key in _NAMED:
        return _NAMED[key]
    m = _FIX_RE.match(key)
    if not m:
        raise DataTypeError(
            f"unknown data type {name!r}; expected double, single, boolean, int8..uint32, "
            "sfixW_EnF or ufixW_EnF"
        )
    sign, word, neg, exp = m.groups()
    frac = 0 if exp is None else (int(exp) if neg else -int(exp))
    try:
        return fixdt(sign == "s", int(word), frac)
    except DataTypeError as e:
        # the user's string, not only the number at fault ("word length 99 out of range")
        message = str(e)     # (the fraction-length error names the type already)
        raise DataTypeError(message if message.startswith(key) else f"data type {name!r}: {message}") from None
