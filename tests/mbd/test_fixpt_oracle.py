"""Randomized check of mbd.fixpt against fxpmath, the independent oracle (docs/fixed-point.md R3-R6, R8).

Each *configuration* draws random operand types (signedness, word length 2..32, fraction length
from -12 to word + 12, i.e. negative and longer than the word), a random output type, one of the six
rounding modes and one of the two overflow modes (cycled, so every mode pair gets the same share);
then a batch of random operands (uniform over the stored range, mixed with the range ends, small
values and, for conversions, constructed ties) is computed by ``mbd.fixpt`` and by fxpmath, and every
result must be identical. A *case* is one (operands, types, rounding, overflow) combination; the
default run checks more than 100 000 cases (the count is printed: run with ``-s`` to see it), the
``slow`` variant fifty times as many. Seed: ``numpy.random.default_rng(2026)``.

Checked operations and how fxpmath acts as the oracle:

* ``quantize`` (double -> fixed): ``Fxp(x, signed, word, frac, rounding=, overflow=)``.
* ``convert`` (fixed -> fixed): fxpmath's own conversion ``Fxp(...).set_val(source_fxp)``.
* ``add``, ``sub``, ``mul``: fxpmath's full-precision operator (``a + b`` etc. with its default
  ``optimal`` sizing, exact on the raw integers), its real value, quantized by fxpmath into the
  output type.
* ``div``: fxpmath's ``truediv`` cannot be the oracle as such: its ``raw`` method always floors
  (``(a << k) // b``) whatever the rounding mode. Its ``repr`` method divides the real values in
  float64 and quantizes; we do the same by hand (numpy's IEEE division of fxpmath's real values,
  quantized by fxpmath), restricted to ``|q_a * 2**max(k, 0)| < 2**52`` (``k = F_out + F_b - F_a``)
  and ``b != 0``. In that domain the float quotient provably rounds like the exact one: the exact
  quotient ``N/D`` is either a multiple of 1/2 (then exactly representable) or at least
  ``1/(2|D|)`` from every multiple of 1/2, while the float error is at most ``|N/D| * 2**-53 <
  1/(2|D|)``. Outside that domain (large scalings, and division by zero per R8) division is
  checked against an exact ``fractions.Fraction`` oracle (``div_exact``) written from the
  definitions, not from ``mbd.fixpt``.

Mode names (fxpmath 0.4.10): floor -> ``floor``, ceiling -> ``ceil``, zero -> ``fix``,
nearest -> ``nearest_posinf``, round -> ``nearest_away``, convergent -> ``around``. If an older
fxpmath lacks a mode, that mode alone falls back to the Fraction oracle (reported in the summary).

fxpmath corners worked around (not bugs of mbd.fixpt):

1. fxpmath rounds through float64 (``value * 2**frac`` then ``np.floor``/...), and its ``wrap`` casts
   that float to int64. So every value it is handed is kept exact: full-precision raw results below
   2**53 (add/sub: the fraction lengths are redrawn when the aligned sum could exceed 53 bits; mul:
   when ``bits(a) + bits(b) > 53`` the larger operand is right-shifted until the product fits), and
   scaled values below 2**62. ``+-inf`` and NaN are not handed to fxpmath (``astype(int)`` of them is
   undefined); R11 has its own unit tests.
2. fxpmath sizes ``a - b`` of two unsigned operands as unsigned, so a negative difference comes
   out saturated at 0 before our output type is applied, and numpy promotes mixed uint64/int64 raw
   arrays to float64. Unsigned operand types are therefore handed to fxpmath as the signed type one
   bit wider, which holds exactly the same values.
3. fxpmath's Fxp-to-Fxp conversion first casts the scaled raw value to the source's value dtype:
   for a source built from raw integers with ``n_frac <= 0`` that dtype is ``int``, which truncates
   toward zero *before* the rounding mode is applied (e.g. 7 at frac 0 to frac -1 with ``around``
   gives 3, not 4). Sources are built from their (exact) float real values, which keeps the value
   dtype float.
4. fxpmath picks its integer path by the magnitude of the *real* input: from 2**64 on it switches
   to Python-int (object) arrays and skips the rounding step altogether (``_round`` passes object
   arrays through, and ``int()`` then truncates toward zero). With negative fraction lengths a real
   value can be that large while its stored value is small, so reals of 2**63 or more are handed
   to fxpmath pre-scaled by ``2**F_out`` (exact) as the same word with fraction length 0.
"""
from __future__ import annotations

import time
import warnings
from fractions import Fraction

import numpy as np
import pytest

fxpmath = pytest.importorskip("fxpmath")
from fxpmath import Fxp  # noqa: E402

from mbd import fixpt as fx  # noqa: E402
from mbd.types import DataType, fixdt  # noqa: E402

from support.exact import ref_round  # noqa: E402

SEED = 2026
BATCH = 48
# x 7 operations x BATCH operands = 100 800 cases by default (this test is in the fast tier, and fxpmath
# costs about 0.1 ms a case); the slow variant checks 5 040 000, what it checked before
CONFIGS_PER_OP = 300

FXP_ROUNDING = {
    "floor": "floor", "ceiling": "ceil", "zero": "fix",
    "nearest": "nearest_posinf", "round": "nearest_away", "convergent": "around",
}
MODE_PAIRS = [(r, o) for r in fx.ROUNDING_MODES for o in fx.OVERFLOW_MODES]


def _fxpmath_supports(mode: str) -> bool:
    try:
        Fxp(0.5, True, 8, 0, rounding=mode)
        return True
    except ValueError:
        return False


FXP_SUPPORTED = {m: _fxpmath_supports(FXP_ROUNDING[m]) for m in fx.ROUNDING_MODES}


# ------------------------------------------------------------------ independent exact reference
def ref_fit(q: int, t: DataType, ovf: str) -> int:
    lo, hi = t.min_stored, t.max_stored
    if ovf == "saturate":
        return max(lo, min(hi, q))
    return (q - lo) % (1 << t.word) + lo


def pow2(e: int) -> Fraction:
    return Fraction(2) ** e


# ------------------------------------------------------------------ fxpmath side
def fxp_operand(stored: np.ndarray, t: DataType) -> Fxp:
    """An fxpmath array holding exactly the values ``stored * 2**-frac`` (corners 2 and 3)."""
    reals = np.ldexp(stored.astype(np.float64), -t.frac)
    word = t.word if t.signed else t.word + 1
    return Fxp(reals, True, word, t.frac)


def fxp_quantize(reals: np.ndarray, out: DataType, rnd: str, ovf: str) -> list[int]:
    if not FXP_SUPPORTED[rnd]:  # fallback for an fxpmath without this mode (see docstring)
        return [ref_fit(ref_round(Fraction(float(x)) * pow2(out.frac), rnd), out, ovf) for x in reals]
    # Corner 4: a real value of 2**63 or more (negative fraction lengths) is handed over pre-scaled
    # by 2**F_out (exact) with fraction length 0.
    big = np.abs(reals) >= 2.0**63
    result = np.zeros(len(reals), dtype=object)
    for mask, values, frac in ((~big, reals, out.frac), (big, np.ldexp(reals, out.frac), 0)):
        if mask.any():
            o = Fxp(values[mask], out.signed, out.word, frac, rounding=FXP_ROUNDING[rnd], overflow=ovf)
            result[mask] = [int(v) for v in np.atleast_1d(o.val).tolist()]
    return result.tolist()


def fxp_convert(src: Fxp, out: DataType, rnd: str, ovf: str) -> list[int]:
    if not FXP_SUPPORTED[rnd]:
        return fxp_quantize(src.get_val(dtype=float), out, rnd, ovf)
    o = Fxp(None, out.signed, out.word, out.frac, rounding=FXP_ROUNDING[rnd], overflow=ovf)
    o.set_val(src)
    return [int(v) for v in o.val.tolist()]


# ------------------------------------------------------------------ random draws
def rand_type(rng: np.random.Generator, wmin: int = 2) -> DataType:
    signed = bool(rng.random() < 0.5)
    word = int(rng.integers(wmin, 33))
    return fixdt(signed, word, int(rng.integers(-12, word + 13)))


def rand_out(rng: np.random.Generator, full_frac: int) -> DataType:
    """An output type whose fraction length is a few bits below the full precision (often 1..3
    bits, so that ties are frequent), sometimes above it (exact left shifts)."""
    drop = int(rng.integers(1, 4)) if rng.random() < 0.4 else int(rng.integers(-8, 25))
    signed = bool(rng.random() < 0.5)
    return fixdt(signed, int(rng.integers(2, 33)), full_frac - drop)


def rand_stored(rng: np.random.Generator, t: DataType, n: int) -> np.ndarray:
    lo, hi = t.min_stored, t.max_stored
    v = rng.integers(lo, hi + 1, size=n, dtype=np.int64)
    pick = rng.random(n)
    ends = np.array([lo, hi, 0, 1, min(lo + 1, hi), max(hi - 1, lo)], dtype=np.int64)
    v = np.where(pick < 0.12, rng.choice(ends, n), v)
    small = np.clip(rng.integers(-9, 10, n), lo, hi)
    return np.where((pick >= 0.12) & (pick < 0.27), small, v)


def bit_length(v: np.ndarray) -> np.ndarray:
    """Bit length of |v| for |v| < 2**53 (frexp's exponent of a positive integer)."""
    return np.frexp(np.abs(v).astype(np.float64))[1]


def rand_doubles(rng: np.random.Generator, out: DataType, n: int) -> np.ndarray:
    """Doubles x = m * 2**-(L + F_out) with |m| < 2**52: exact ties, exact values, near-ties and
    arbitrary values, from far below one LSB to beyond the output range."""
    low = rng.integers(0, 31, n)  # L: bits below the output LSB
    nbits = rng.integers(0, np.minimum(out.word + 5 + low, 52) + 1)
    mag = rng.integers(0, 2**nbits, dtype=np.int64)
    kind = rng.random(n)
    unit = np.int64(1) << low
    base = (mag >> low) << low
    half = np.where(low > 0, unit >> 1, 0)
    mag = np.where(kind < 0.25, base + half, mag)  # exact tie (or exact value when L == 0)
    mag = np.where((kind >= 0.25) & (kind < 0.35), base, mag)  # exact value
    mag = np.where((kind >= 0.35) & (kind < 0.45), base + half + rng.choice([-1, 1], n), mag)
    mag = np.abs(mag)
    sign = np.where(rng.random(n) < 0.5, -1, 1)
    return np.ldexp((sign * mag).astype(np.float64), -(low + out.frac))


# ------------------------------------------------------------------ the run
class Tally:
    def __init__(self) -> None:
        self.cases = 0
        self.configs = 0
        self.per_op: dict[str, int] = {}
        self.ties = {m: 0 for m in fx.ROUNDING_MODES}
        self.overflows = {o: 0 for o in fx.OVERFLOW_MODES}
        self.mismatches: list[dict] = []
        self.mismatch_count = 0

    def check(self, op: str, args: list[tuple], types: tuple, out: DataType, rnd: str, ovf: str,
              ours: list, oracle: list, scaled: np.ndarray | None) -> None:
        self.configs += 1
        self.cases += len(ours)
        self.per_op[op] = self.per_op.get(op, 0) + len(ours)
        if scaled is not None:
            self.ties[rnd] += int(np.count_nonzero(scaled - np.floor(scaled) == 0.5))
            fl = np.floor(scaled)
            self.overflows[ovf] += int(np.count_nonzero((fl > out.max_stored) | (fl < out.min_stored)))
        for i, (a, b) in enumerate(zip(ours, oracle)):
            if a != b:
                self.mismatch_count += 1
                if len(self.mismatches) < 10:
                    self.mismatches.append(dict(op=op, operands=args[i], types=[str(t) for t in types],
                                                out=str(out), rnd=rnd, ovf=ovf, ours=a, oracle=b))


def run_oracle(configs_per_op: int, seed: int = SEED) -> Tally:
    rng = np.random.default_rng(seed)
    tally = Tally()
    for c in range(configs_per_op):
        for op_index, op in enumerate(("quantize", "convert", "add", "sub", "mul", "div", "div_exact")):
            rnd, ovf = MODE_PAIRS[(c * 7 + op_index) % len(MODE_PAIRS)]
            globals()["_check_" + op](rng, tally, rnd, ovf)
    return tally


def _check_quantize(rng, tally, rnd, ovf):
    out = rand_type(rng)
    x = rand_doubles(rng, out, BATCH)
    ours = [fx.quantize(float(v), out, rnd, ovf) for v in x]
    tally.check("quantize", [(float(v),) for v in x], (), out, rnd, ovf, ours,
                fxp_quantize(x, out, rnd, ovf), np.ldexp(x, out.frac))


def _check_convert(rng, tally, rnd, ovf):
    src = rand_type(rng)
    out = rand_out(rng, src.frac)
    a = rand_stored(rng, src, BATCH)
    f = fx.converter(src, out, rnd, ovf)
    ours = [f(int(v)) for v in a]
    tally.check("convert", [(int(v),) for v in a], (src,), out, rnd, ovf, ours,
                fxp_convert(fxp_operand(a, src), out, rnd, ovf),
                np.ldexp(a.astype(np.float64), out.frac - src.frac))


def _additive_types(rng):
    while True:  # corner 1: the aligned exact sum must stay below 2**53
        ta, tb = rand_type(rng), rand_type(rng)
        f = max(ta.frac, tb.frac)
        if max(ta.word + f - ta.frac, tb.word + f - tb.frac) + 2 <= 53:
            return ta, tb, f


def _check_add(rng, tally, rnd, ovf, op="add"):
    ta, tb, f = _additive_types(rng)
    out = rand_out(rng, f)
    a, b = rand_stored(rng, ta, BATCH), rand_stored(rng, tb, BATCH)
    fa, fb = fxp_operand(a, ta), fxp_operand(b, tb)
    full = fa + fb if op == "add" else fa - fb
    assert full.n_frac == f
    reals = full.get_val(dtype=float)
    g = (fx.adder if op == "add" else fx.subtracter)(ta, tb, out, rnd, ovf)
    ours = [g(int(x), int(y)) for x, y in zip(a, b)]
    tally.check(op, list(zip(a.tolist(), b.tolist())), (ta, tb), out, rnd, ovf, ours,
                fxp_quantize(reals, out, rnd, ovf), np.ldexp(reals, out.frac))


def _check_sub(rng, tally, rnd, ovf):
    _check_add(rng, tally, rnd, ovf, op="sub")


def _check_mul(rng, tally, rnd, ovf):
    ta, tb = rand_type(rng), rand_type(rng)
    out = rand_out(rng, ta.frac + tb.frac)
    a, b = rand_stored(rng, ta, BATCH), rand_stored(rng, tb, BATCH)
    excess = np.maximum(bit_length(a) + bit_length(b) - 53, 0)  # corner 1
    big_a = np.abs(a) >= np.abs(b)
    a = np.where(big_a, a >> excess, a)
    b = np.where(big_a, b, b >> excess)
    full = fxp_operand(a, ta) * fxp_operand(b, tb)
    assert full.n_frac == ta.frac + tb.frac
    reals = full.get_val(dtype=float)
    g = fx.multiplier(ta, tb, out, rnd, ovf)
    ours = [g(int(x), int(y)) for x, y in zip(a, b)]
    tally.check("mul", list(zip(a.tolist(), b.tolist())), (ta, tb), out, rnd, ovf, ours,
                fxp_quantize(reals, out, rnd, ovf), np.ldexp(reals, out.frac))


def _check_div(rng, tally, rnd, ovf):
    while True:  # the exactness domain of the float quotient (see the module docstring)
        ta, tb = rand_type(rng), rand_type(rng)
        out = rand_out(rng, ta.frac - tb.frac)
        k = out.frac + tb.frac - ta.frac
        if ta.word + max(k, 0) <= 52:
            break
    a, b = rand_stored(rng, ta, BATCH), rand_stored(rng, tb, BATCH)
    b = np.where(b == 0, 1, b)
    with np.errstate(all="raise"):
        reals = fxp_operand(a, ta).get_val(dtype=float) / fxp_operand(b, tb).get_val(dtype=float)
    g = fx.divider(ta, tb, out, rnd, ovf)
    ours = [g(int(x), int(y)) for x, y in zip(a, b)]
    tally.check("div", list(zip(a.tolist(), b.tolist())), (ta, tb), out, rnd, ovf, ours,
                fxp_quantize(reals, out, rnd, ovf), np.ldexp(reals, out.frac))


def _check_div_exact(rng, tally, rnd, ovf):
    ta, tb = rand_type(rng), rand_type(rng)
    # scalings k = F_out + F_b - F_a up to 40, far outside the float-exact domain of _check_div
    out = fixdt(bool(rng.random() < 0.5), int(rng.integers(2, 33)),
                ta.frac - tb.frac + int(rng.integers(-12, 41)))
    a, b = rand_stored(rng, ta, BATCH), rand_stored(rng, tb, BATCH)
    g = fx.divider(ta, tb, out, rnd, ovf)
    ours, oracle = [], []
    for x, y in zip(a.tolist(), b.tolist()):
        ours.append(g(x, y))
        if y == 0:  # R8
            oracle.append(out.max_stored if x > 0 else out.min_stored if x < 0 else 0)
        else:
            exact = Fraction(x) * pow2(-ta.frac) / (Fraction(y) * pow2(-tb.frac)) * pow2(out.frac)
            oracle.append(ref_fit(ref_round(exact, rnd), out, ovf))
    tally.check("div_exact", list(zip(a.tolist(), b.tolist())), (ta, tb), out, rnd, ovf, ours,
                oracle, None)


def _report(tally: Tally, seconds: float) -> str:
    fallback = [m for m, ok in FXP_SUPPORTED.items() if not ok]
    return (
        f"fxpmath {fxpmath.__version__} oracle: {tally.cases} cases in {tally.configs} type/mode "
        f"configurations, {tally.mismatch_count} mismatches, {seconds:.1f} s; per op {tally.per_op}; "
        f"exact ties per rounding mode {tally.ties}; overflows per mode {tally.overflows}"
        + (f"; Fraction fallback for {fallback}" if fallback else "")
    )


def _run_and_assert(configs_per_op: int, min_cases: int) -> None:
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # fxpmath's inaccuracy/object-dtype warnings
        tally = run_oracle(configs_per_op)
    report = _report(tally, time.perf_counter() - t0)
    print("\n" + report)
    assert tally.mismatch_count == 0, report + "\nfirst mismatches:\n" + "\n".join(
        str(m) for m in tally.mismatches)
    assert tally.cases >= min_cases, report
    # The draw must actually exercise every rounding mode on ties and both overflow modes.
    assert all(n >= 100 for n in tally.ties.values()), report
    assert all(n >= 100 for n in tally.overflows.values()), report


def test_R3_R4_R5_R6_R8_against_fxpmath_oracle():
    """R3 rounding, R4 overflow, R5 conversion, R6 add/sub/mul, R8 division: >= 100 000 cases."""
    _run_and_assert(CONFIGS_PER_OP, 100_000)


@pytest.mark.slow
def test_R3_R4_R5_R6_R8_against_fxpmath_oracle_slow():
    """The same with fifty times as many cases (run with ``-m slow``)."""
    _run_and_assert(50 * CONFIGS_PER_OP, 5_000_000)


def test_R3_fxpmath_mode_names_mean_what_the_oracle_assumes():
    """Pins the oracle's mode mapping, and that fxpmath's default ``trunc`` is round-toward-zero
    (C's integer ``/``), not floor (C's ``>>``)."""
    x = np.array([2.5, -2.5, 3.5, -3.5, 2.25, -2.75])
    expected = {
        "floor": [2, -3, 3, -4, 2, -3], "ceiling": [3, -2, 4, -3, 3, -2],
        "zero": [2, -2, 3, -3, 2, -2], "nearest": [3, -2, 4, -3, 2, -3],
        "round": [3, -3, 4, -4, 2, -3], "convergent": [2, -2, 4, -4, 2, -3],
    }
    for mode, want in expected.items():
        if FXP_SUPPORTED[mode]:
            got = Fxp(x, True, 8, 0, rounding=FXP_ROUNDING[mode]).val.tolist()
            assert got == want, mode
    default = Fxp(x, True, 8, 0)
    assert default.config.rounding == "trunc"
    assert default.val.tolist() == expected["zero"]
