"""Physical units of signals: parsed into a dimension and a scale, so that mixing them can be refused.

A unit string (``model.log(..., unit="m/s")``, a plant's ``units=``) is a product of factors,
each a symbol of :data:`UNITS` with an optional integer exponent (``m/s^2``, ``m/s**2``, ``N*m``,
``kg.m2``, ``1/s``), factors joined by ``*``, ``.``, ``·`` or a space and divided by ``/`` (every
factor after a ``/`` is in the denominator, as ``kg/m*s`` would be ambiguous otherwise: write
``kg/(m*s)`` as ``kg/m/s``). ``"1"``, ``"-"`` and ``""`` are dimensionless.

Why a table and not pint: the requirements need dimensional checks on a few dozen automotive
units, and a table costs nothing to import (``mbd --help`` and every requirement check load it),
while pint's registry takes a large fraction of a second to build and would be a dependency for
that alone. The table's choices, which pint does not make the same way:

* **angle is a dimension** (``rad``; ``deg`` = pi/180 rad, ``rev`` = 2 pi rad, ``rpm`` = rev/min):
  a throttle fraction (``1``) minus a grade in degrees is refused, where pint, for which the
  radian is dimensionless, would allow it;
* units of one dimension with different scales (``m/s`` and ``km/h``, ``1`` and ``%``) are
  compatible but not equal: an expression evaluates numbers as logged, without converting, so
  ``v - v_kmh`` would be wrong by a factor 3.6, and it is refused too (:meth:`Unit.same`);
* ``degC`` is its own unit (an offset scale): equal to ``degC`` only.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

from mbd.errors import MbdError

__all__ = ["Unit", "UnitError", "UNITS", "DIMENSIONLESS", "parse_unit"]

#: the base dimensions, in the order of :attr:`Unit.dims`
BASE = ("m", "kg", "s", "A", "K", "rad")


class UnitError(MbdError, ValueError):
    """A unit string that the table cannot parse (a bad value: also a ValueError)."""


@dataclass(frozen=True)
class Unit:
    """A parsed unit: exponents of :data:`BASE` and the scale to the SI (radian) unit of that
    dimension. ``text`` is the string as declared."""

    dims: tuple[int, ...]
    scale: float
    text: str
    offset: bool = False        # a temperature scale with an offset (degC): equal to itself only

    def compatible(self, other: "Unit") -> bool:
        """The same dimension (a conversion would make them equal)."""
        return self.dims == other.dims and not (self.offset or other.offset)

    def same(self, other: "Unit") -> bool:
        """The same dimension and scale: numbers in the two units may be added or compared."""
        if self.offset or other.offset:
            return self.offset and other.offset and self.text == other.text
        return self.dims == other.dims and math.isclose(self.scale, other.scale, rel_tol=1e-12)

    @property
    def dimensionless(self) -> bool:
        return not any(self.dims) and not self.offset

    def __mul__(self, other: "Unit") -> "Unit":
        return Unit(tuple(a + b for a, b in zip(self.dims, other.dims)), self.scale * other.scale,
                    _join(self.text, "*", other.text))

    def __truediv__(self, other: "Unit") -> "Unit":
        return Unit(tuple(a - b for a, b in zip(self.dims, other.dims)), self.scale / other.scale,
                    _join(self.text, "/", other.text))

    def __str__(self) -> str:
        return self.text

    def si(self) -> str:
        """The dimension in base units (``m*s^-1``), for messages."""
        parts = [f"{b}" if e == 1 else f"{b}^{e}" for b, e in zip(BASE, self.dims) if e]
        return "*".join(parts) or "1"


def _join(a: str, op: str, b: str) -> str:
    if op == "*":
        return b if a in ("1", "") else a if b in ("1", "") else f"{a}*{b}"
    return a if b in ("1", "") else f"{a}/({b})" if ("*" in b or "/" in b) else f"{a}/{b}"


def _u(m: int = 0, kg: int = 0, s: int = 0, A: int = 0, K: int = 0, rad: int = 0) -> tuple[int, ...]:
    return (m, kg, s, A, K, rad)


_PI = math.pi
#: symbol -> (dimension, scale to SI). SI prefixes are written out for the units where they are
#: common, rather than parsed, so that ``ms`` (millisecond) and ``min`` are never misread.
UNITS: dict[str, tuple[tuple[int, ...], float]] = {
    # dimensionless
    "1": (_u(), 1.0), "-": (_u(), 1.0), "%": (_u(), 0.01), "ppm": (_u(), 1e-6),
    # length, mass, time
    "m": (_u(m=1), 1.0), "km": (_u(m=1), 1e3), "cm": (_u(m=1), 1e-2), "mm": (_u(m=1), 1e-3),
    "kg": (_u(kg=1), 1.0), "g": (_u(kg=1), 1e-3), "t": (_u(kg=1), 1e3),
    "s": (_u(s=1), 1.0), "ms": (_u(s=1), 1e-3), "us": (_u(s=1), 1e-6), "min": (_u(s=1), 60.0),
    "h": (_u(s=1), 3600.0),
    # speed
    "kph": (_u(m=1, s=-1), 1 / 3.6), "mph": (_u(m=1, s=-1), 0.44704),
    # angle and rotation
    "rad": (_u(rad=1), 1.0), "deg": (_u(rad=1), _PI / 180), "rev": (_u(rad=1), 2 * _PI),
    "rpm": (_u(rad=1, s=-1), 2 * _PI / 60),
    # frequency, force, pressure, energy, power
    "Hz": (_u(s=-1), 1.0), "N": (_u(m=1, kg=1, s=-2), 1.0), "kN": (_u(m=1, kg=1, s=-2), 1e3),
    "Nm": (_u(m=2, kg=1, s=-2), 1.0), "Pa": (_u(m=-1, kg=1, s=-2), 1.0), "kPa": (_u(m=-1, kg=1, s=-2), 1e3),
    "bar": (_u(m=-1, kg=1, s=-2), 1e5), "J": (_u(m=2, kg=1, s=-2), 1.0), "kJ": (_u(m=2, kg=1, s=-2), 1e3),
    "W": (_u(m=2, kg=1, s=-3), 1.0), "kW": (_u(m=2, kg=1, s=-3), 1e3),
    # electrical, temperature
    "A": (_u(A=1), 1.0), "mA": (_u(A=1), 1e-3), "V": (_u(m=2, kg=1, s=-3, A=-1), 1.0),
    "mV": (_u(m=2, kg=1, s=-3, A=-1), 1e-3), "Ohm": (_u(m=2, kg=1, s=-3, A=-2), 1.0),
    "K": (_u(K=1), 1.0),
}
#: spelled-out or common alternative names
ALIASES = {"sec": "s", "meter": "m", "degree": "deg", "degrees": "deg", "ohm": "Ohm", "percent": "%"}

DIMENSIONLESS = Unit(_u(), 1.0, "1")
_FACTOR = re.compile(r"^([A-Za-z%\-]+?|1)(?:\^?(-?\d+))?$")


def parse_unit(text: str | None) -> Unit | None:
    """The :class:`Unit` of a unit string; None for None (no unit declared). An unknown symbol
    or a malformed string is a :class:`UnitError` naming it and the known symbols."""
    if text is None:
        return None
    raw = str(text)
    s = raw.strip()
    s = ALIASES.get(s, s)
    if s in ("", "1", "-"):
        return Unit(_u(), 1.0, raw.strip() or "1")
    if s == "degC":
        return Unit(_u(K=1), 1.0, "degC", offset=True)
    dims, scale = [0] * len(BASE), 1.0
    num, *dens = s.replace("**", "^").split("/")
    for sign, group in [(1, num)] + [(-1, d) for d in dens]:
        factors = [f for f in re.split(r"[*.·\s]+", group.strip()) if f]
        if not factors:
            raise UnitError(f"unit {raw!r}: an empty factor around '/'")
        for f in factors:
            m = _FACTOR.match(f)
            if m is None or m.group(1) not in UNITS:
                raise UnitError(f"unit {raw!r}: unknown symbol {f!r}; known: {', '.join(sorted(UNITS))} "
                                "(mbd.units.UNITS), combined with * / ^")
            exp = int(m.group(2)) if m.group(2) else 1
            d, sc = UNITS[m.group(1)]
            for i, e in enumerate(d):
                dims[i] += sign * exp * e
            scale *= sc ** (sign * exp)
    return Unit(tuple(dims), scale, raw.strip())
