"""Helpers shared by the block modules."""
from __future__ import annotations

from mbd import fixpt
from mbd.errors import ParameterError
from mbd.types import DataType, parse_type


def opt_type(t: "DataType | str | None") -> DataType | None:
    return parse_type(t) if t is not None else None


def check_modes(path: str, rnd: str, ovf: str) -> None:
    try:
        fixpt.check_rounding(rnd)
        fixpt.check_overflow(ovf)
    except Exception as e:  # re-raised with the block path
        raise ParameterError(f"{path}: {e}") from None


def representable(path: str, what: str, value: float, t: DataType) -> None:
    """Raise ParameterError when ``value`` lies outside ``t``'s range (beyond half an LSB)."""
    if t.is_fixed or t.is_bool:
        lo, hi = t.min_real - t.eps / 2, t.max_real + t.eps / 2
        if not lo <= value <= hi:
            raise ParameterError(f"{path}: {what} = {value!r} is not representable in {t.name} "
                                 f"(range [{t.min_real:g}, {t.max_real:g}])")
