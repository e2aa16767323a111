/*
 * mbd_fixpt.h -- the fixed-point runtime of the mbd C backend.
 *
 * Every helper computes exactly what mbd/fixpt.py computes (docs/fixed-point.md is the normative
 * spec; R3 rounding, R4 overflow, R5/R11 double -> fixed), bit for bit, for every argument that
 * meets the helper's documented precondition. The preconditions are guaranteed by the C backend's
 * range analysis; they are what makes the helpers free of undefined behaviour, they are not
 * checked at run time.
 *
 * Rules this file keeps (and tests/codegen/test_runtime.py checks):
 *
 *   - C99, every function `static inline`; the only includes are <stdint.h> and, inside
 *     `#if MBD_USE_FLOAT` only, <math.h> (for the double -> fixed helpers).
 *   - No undefined behaviour: no signed overflow (every intermediate is bounded by the
 *     preconditions), no shift by the width or more, never a left shift of a negative value, and
 *     `&` only on unsigned operands. A right shift of a negative value (implementation-defined in
 *     C99) is used only when the target says it is an arithmetic (floor) shift.
 *   - Warning-free under -std=c99 -pedantic -Wall -Wextra -Wconversion -Wsign-conversion
 *     -Wshadow -Wcast-qual -Wundef, also where int is 16 bits (AVR): every narrowing or
 *     signedness change is an explicit cast.
 *
 * Configuration (the generated code includes the ECU's `mbd_target.h` before this file):
 *
 *   MBD_ARITHMETIC_SHIFT  required, 0 or 1. 1: `x >> s` of a negative signed value is an arithmetic
 *                         (floor) shift on this target, and the floor shift uses it. 0: a portable
 *                         formula that never shifts a negative value.
 *   MBD_USE_FLOAT         optional, 0 or 1 (default 0). 1 declares the double -> fixed helpers
 *                         (mbd_d2q_*); they need an IEEE 754 binary64 `double`. Its size is
 *                         checked at compile time (so avr-gcc 5.4, whose double is 32 bits, fails
 *                         to compile them instead of computing wrong results).
 *
 * Names: i32 = int32_t, i64 = int64_t; <mode> is one of the six rounding modes of R3:
 *   floor (toward -inf), ceiling (toward +inf), zero (toward 0), nearest (ties toward +inf),
 *   round (ties away from zero), convergent (ties to even).
 *
 *   mbd_shr_<mode>_i32(x, s), mbd_shr_<mode>_i64(x, s)   round(x * 2^-s)   = fixpt.shift_round
 *   mbd_div_<mode>_i32(n, d), mbd_div_<mode>_i64(n, d)   round(n / d)      = fixpt.div_round
 *   mbd_sat_i32(x, lo, hi), mbd_sat_i64(x, lo, hi)       clamp             = fixpt.saturate
 *   mbd_wrap_s_i64(x, w), mbd_wrap_u_i64(x, w)           modulo 2^w        = fixpt.wrap
 *   mbd_d2q_<mode>(v, lo, hi)                             round, saturate   = fixpt.quantize
 *   mbd_d2q_wrap_<mode>(v, w, is_signed)                  round, wrap       = fixpt.quantize
 */
#ifndef MBD_FIXPT_H
#define MBD_FIXPT_H

#include <stdint.h>

#ifndef MBD_ARITHMETIC_SHIFT
#error "mbd_fixpt.h: MBD_ARITHMETIC_SHIFT is not defined (include the ECU's mbd_target.h first)"
#endif
#if MBD_ARITHMETIC_SHIFT != 0 && MBD_ARITHMETIC_SHIFT != 1
#error "mbd_fixpt.h: MBD_ARITHMETIC_SHIFT must be 0 or 1"
#endif
#ifndef MBD_USE_FLOAT
#define MBD_USE_FLOAT 0
#endif
#if MBD_USE_FLOAT != 0 && MBD_USE_FLOAT != 1
#error "mbd_fixpt.h: MBD_USE_FLOAT must be 0 or 1"
#endif

/* =============================================================================================
 * Rounding right shifts: round(x * 2^-s) with the rounding mode in the name (fixpt.shift_round
 * for s > 0; a shift by s <= 0 is an exact left shift the generated code writes itself).
 *
 * Preconditions: 1 <= s <= 30 (i32) or 1 <= s <= 62 (i64), and |x| + 2^s <= INT32_MAX
 * (resp. INT64_MAX). So x is never the type's minimum, -x never overflows, and neither does
 * x + 2^(s-1) or -x + 2^(s-1) (the rounding biases below).
 *
 * Floor is the floor shift x >> s; all other modes are floor of an adjusted value, with
 * h = 2^(s-1):
 *   ceiling     -floor(-x)
 *   zero        x >= 0 ? floor(x) : -floor(-x)
 *   nearest     floor(x + h)                                   (ties toward +inf)
 *   round       x >= 0 ? floor(x + h) : -floor(-x + h)          (ties away from zero)
 *   convergent  floor(x + h - 1 + odd), odd = (floor(x) is odd) (ties to even)
 * (odd is tested with % 2 != 0, never with & on a possibly negative value.)
 * ============================================================================================= */

/* floor(x * 2^-s). MBD_ARITHMETIC_SHIFT: x >> s. Otherwise, for x < 0:
 * floor(x / 2^s) = -ceil(-x / 2^s) = -(floor((-x - 1) / 2^s) + 1), where -x - 1 >= 0. */
static inline int32_t mbd_shr_floor_i32(int32_t x, unsigned s)
{
#if MBD_ARITHMETIC_SHIFT
    /* Justified suppression: cppcheck's shiftNegativeLHS calls a shift of a negative value
     * undefined; for a RIGHT shift C99 6.5.7p5 makes it implementation-defined, and this branch
     * is compiled only where the target profile states that it is the arithmetic (floor) shift.
     * (cppcheck must run with --inline-suppr.) */
    /* cppcheck-suppress shiftNegativeLHS */
    return x >> s;
#else
    return x >= 0 ? x >> s : -(((-x) - 1) >> s) - 1;
#endif
}

/* floor(x * 2^-s); see mbd_shr_floor_i32. */
static inline int64_t mbd_shr_floor_i64(int64_t x, unsigned s)
{
#if MBD_ARITHMETIC_SHIFT
    /* Justified suppression: cppcheck's shiftNegativeLHS calls a shift of a negative value
     * undefined; for a RIGHT shift C99 6.5.7p5 makes it implementation-defined, and this branch
     * is compiled only where the target profile states that it is the arithmetic (floor) shift.
     * (cppcheck must run with --inline-suppr.) */
    /* cppcheck-suppress shiftNegativeLHS */
    return x >> s;
#else
    return x >= 0 ? x >> s : -(((-x) - 1) >> s) - 1;
#endif
}

/* ceil(x * 2^-s) = -floor(-x * 2^-s). */
static inline int32_t mbd_shr_ceiling_i32(int32_t x, unsigned s)
{
    return -mbd_shr_floor_i32(-x, s);
}

/* ceil(x * 2^-s) = -floor(-x * 2^-s). */
static inline int64_t mbd_shr_ceiling_i64(int64_t x, unsigned s)
{
    return -mbd_shr_floor_i64(-x, s);
}

/* trunc(x * 2^-s): floor for x >= 0, ceiling for x < 0. */
static inline int32_t mbd_shr_zero_i32(int32_t x, unsigned s)
{
    return x >= 0 ? mbd_shr_floor_i32(x, s) : -mbd_shr_floor_i32(-x, s);
}

/* trunc(x * 2^-s): floor for x >= 0, ceiling for x < 0. */
static inline int64_t mbd_shr_zero_i64(int64_t x, unsigned s)
{
    return x >= 0 ? mbd_shr_floor_i64(x, s) : -mbd_shr_floor_i64(-x, s);
}

/* x * 2^-s to the nearest integer, ties toward +inf: floor(x + h). */
static inline int32_t mbd_shr_nearest_i32(int32_t x, unsigned s)
{
    return mbd_shr_floor_i32(x + ((int32_t)1 << (s - 1u)), s);
}

/* x * 2^-s to the nearest integer, ties toward +inf: floor(x + h). */
static inline int64_t mbd_shr_nearest_i64(int64_t x, unsigned s)
{
    return mbd_shr_floor_i64(x + ((int64_t)1 << (s - 1u)), s);
}

/* x * 2^-s to the nearest integer, ties away from zero: nearest on |x| with the sign of x. */
static inline int32_t mbd_shr_round_i32(int32_t x, unsigned s)
{
    const int32_t h = (int32_t)1 << (s - 1u);
    return x >= 0 ? mbd_shr_floor_i32(x + h, s) : -mbd_shr_floor_i32(h - x, s);
}

/* x * 2^-s to the nearest integer, ties away from zero: nearest on |x| with the sign of x. */
static inline int64_t mbd_shr_round_i64(int64_t x, unsigned s)
{
    const int64_t h = (int64_t)1 << (s - 1u);
    return x >= 0 ? mbd_shr_floor_i64(x + h, s) : -mbd_shr_floor_i64(h - x, s);
}

/* x * 2^-s to the nearest integer, ties to even: floor(x + h - 1 + odd), where odd is 1 when
 * floor(x * 2^-s) is odd. (A tie is rounded down by x + h - 1 and up by x + h; any other value
 * rounds the same with both biases.) */
static inline int32_t mbd_shr_convergent_i32(int32_t x, unsigned s)
{
    const int32_t h = (int32_t)1 << (s - 1u);
    const int32_t odd = (mbd_shr_floor_i32(x, s) % 2 != 0) ? 1 : 0;
    return mbd_shr_floor_i32(x + (h - 1) + odd, s);
}

/* x * 2^-s to the nearest integer, ties to even; see mbd_shr_convergent_i32. */
static inline int64_t mbd_shr_convergent_i64(int64_t x, unsigned s)
{
    const int64_t h = (int64_t)1 << (s - 1u);
    const int64_t odd = (mbd_shr_floor_i64(x, s) % 2 != 0) ? 1 : 0;
    return mbd_shr_floor_i64(x + (h - 1) + odd, s);
}

/* =============================================================================================
 * Rounding division: round(n / d) with the rounding mode in the name (fixpt.div_round).
 *
 * Preconditions: d != 0, n != INT32_MIN (resp. INT64_MIN), d != INT32_MIN (resp. INT64_MIN).
 * Nothing else: the half-way test compares |r| with |d| - |r| (the same as 2|r| against |d|),
 * so 2r is never formed and may exceed the type.
 *
 * With C99's truncating q = n / d and r = n % d, n / d = q + r / d exactly, |r| < |d|, and a
 * nonzero r has the sign of n, so r / d has the sign of the exact quotient (negative iff
 * r < 0 differs from d < 0). The result is q (toward zero) or q + step (away from zero),
 * step = -1 for a negative quotient and +1 otherwise; |q| <= |n| / 2 whenever r != 0, so
 * q + step never overflows.
 * ============================================================================================= */

/* floor(n / d): q, or q - 1 when the exact quotient is negative and not an integer. */
static inline int32_t mbd_div_floor_i32(int32_t n, int32_t d)
{
    const int32_t q = n / d;
    const int32_t r = n % d;
    return (r != 0 && ((r < 0) != (d < 0))) ? q - 1 : q;
}

/* floor(n / d); see mbd_div_floor_i32. */
static inline int64_t mbd_div_floor_i64(int64_t n, int64_t d)
{
    const int64_t q = n / d;
    const int64_t r = n % d;
    return (r != 0 && ((r < 0) != (d < 0))) ? q - 1 : q;
}

/* ceil(n / d): q, or q + 1 when the exact quotient is positive and not an integer. */
static inline int32_t mbd_div_ceiling_i32(int32_t n, int32_t d)
{
    const int32_t q = n / d;
    const int32_t r = n % d;
    return (r != 0 && ((r < 0) == (d < 0))) ? q + 1 : q;
}

/* ceil(n / d); see mbd_div_ceiling_i32. */
static inline int64_t mbd_div_ceiling_i64(int64_t n, int64_t d)
{
    const int64_t q = n / d;
    const int64_t r = n % d;
    return (r != 0 && ((r < 0) == (d < 0))) ? q + 1 : q;
}

/* trunc(n / d): C99's integer division. */
static inline int32_t mbd_div_zero_i32(int32_t n, int32_t d)
{
    return n / d;
}

/* trunc(n / d): C99's integer division. */
static inline int64_t mbd_div_zero_i64(int64_t n, int64_t d)
{
    return n / d;
}

/* n / d to the nearest integer, ties toward +inf (a tie goes away from zero for a positive
 * quotient and toward zero for a negative one). */
static inline int32_t mbd_div_nearest_i32(int32_t n, int32_t d)
{
    const int32_t q = n / d;
    const int32_t r = n % d;
    const int32_t ar = r < 0 ? -r : r;
    const int32_t ad = d < 0 ? -d : d;
    const int32_t step = ((r < 0) != (d < 0)) ? -1 : 1;
    if (ar > ad - ar) {
        return q + step;
    }
    if (ar < ad - ar) {
        return q;
    }
    return step > 0 ? q + 1 : q;
}

/* n / d to the nearest integer, ties toward +inf; see mbd_div_nearest_i32. */
static inline int64_t mbd_div_nearest_i64(int64_t n, int64_t d)
{
    const int64_t q = n / d;
    const int64_t r = n % d;
    const int64_t ar = r < 0 ? -r : r;
    const int64_t ad = d < 0 ? -d : d;
    const int64_t step = ((r < 0) != (d < 0)) ? -1 : 1;
    if (ar > ad - ar) {
        return q + step;
    }
    if (ar < ad - ar) {
        return q;
    }
    return step > 0 ? q + 1 : q;
}

/* n / d to the nearest integer, ties away from zero. */
static inline int32_t mbd_div_round_i32(int32_t n, int32_t d)
{
    const int32_t q = n / d;
    const int32_t r = n % d;
    const int32_t ar = r < 0 ? -r : r;
    const int32_t ad = d < 0 ? -d : d;
    const int32_t step = ((r < 0) != (d < 0)) ? -1 : 1;
    return (ar < ad - ar) ? q : q + step;
}

/* n / d to the nearest integer, ties away from zero; see mbd_div_round_i32. */
static inline int64_t mbd_div_round_i64(int64_t n, int64_t d)
{
    const int64_t q = n / d;
    const int64_t r = n % d;
    const int64_t ar = r < 0 ? -r : r;
    const int64_t ad = d < 0 ? -d : d;
    const int64_t step = ((r < 0) != (d < 0)) ? -1 : 1;
    return (ar < ad - ar) ? q : q + step;
}

/* n / d to the nearest integer, ties to even (of q and q + step, the even one). */
static inline int32_t mbd_div_convergent_i32(int32_t n, int32_t d)
{
    const int32_t q = n / d;
    const int32_t r = n % d;
    const int32_t ar = r < 0 ? -r : r;
    const int32_t ad = d < 0 ? -d : d;
    const int32_t step = ((r < 0) != (d < 0)) ? -1 : 1;
    if (ar > ad - ar) {
        return q + step;
    }
    if (ar < ad - ar) {
        return q;
    }
    return (q % 2 != 0) ? q + step : q;
}

/* n / d to the nearest integer, ties to even; see mbd_div_convergent_i32. */
static inline int64_t mbd_div_convergent_i64(int64_t n, int64_t d)
{
    const int64_t q = n / d;
    const int64_t r = n % d;
    const int64_t ar = r < 0 ? -r : r;
    const int64_t ad = d < 0 ? -d : d;
    const int64_t step = ((r < 0) != (d < 0)) ? -1 : 1;
    if (ar > ad - ar) {
        return q + step;
    }
    if (ar < ad - ar) {
        return q;
    }
    return (q % 2 != 0) ? q + step : q;
}

/* =============================================================================================
 * Overflow (R4): fixpt.saturate and fixpt.wrap of a stored integer.
 * ============================================================================================= */

/* x clamped to [lo, hi]. Precondition: lo <= hi. */
static inline int32_t mbd_sat_i32(int32_t x, int32_t lo, int32_t hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* x clamped to [lo, hi]. Precondition: lo <= hi. */
static inline int64_t mbd_sat_i64(int64_t x, int64_t lo, int64_t hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* x modulo 2^w into [-2^(w-1), 2^(w-1) - 1]: the low w bits of x read as a two's-complement
 * number. Any x; precondition: 2 <= w <= 32. The low bits are taken in uint64_t (the conversion
 * of a negative x is defined, modulo 2^64); the value below 2^32 converts back exactly and the
 * sign correction is done in int64_t. */
static inline int64_t mbd_wrap_s_i64(int64_t x, unsigned w)
{
    const int64_t low = (int64_t)((uint64_t)x & (((uint64_t)1 << w) - 1u));
    return low >= ((int64_t)1 << (w - 1u)) ? low - ((int64_t)1 << w) : low;
}

/* x modulo 2^w into [0, 2^w - 1]: the low w bits of x. Any x; precondition: 1 <= w <= 32
 * (w = 1 is the wrap of a boolean, q & 1). */
static inline int64_t mbd_wrap_u_i64(int64_t x, unsigned w)
{
    return (int64_t)((uint64_t)x & (((uint64_t)1 << w) - 1u));
}

/* =============================================================================================
 * Double -> fixed (R5, R11): fixpt.quantize of an already scaled value v = x * 2^F (the caller
 * multiplies by 2^F, exact unless it over- or underflows).
 *
 * mbd_d2q_<mode>(v, lo, hi): NaN -> 0; otherwise v rounded with the mode, then saturated to
 * [lo, hi] (so -inf -> lo, +inf -> hi). Preconditions: lo <= 0 <= hi (every stored range holds 0)
 * and |lo|, |hi| <= 2^53 (exact in double).
 * How: rounding is monotonic and keeps the integers lo and hi, so v <= lo gives lo and v >= hi
 * gives hi whatever the mode; otherwise lo < v < hi, |v| < 2^53, and the rounding is exact in
 * double: floor(v), ceil(v) and the truncating conversion (int64_t)v are exact. The three
 * nearest modes work on a = |v|: fa = floor(a) and the fraction a - fa are exact (for a >= 0 the
 * fraction's bits are a subset of a's, so it is representable and the subtraction exact), the
 * half-way decision compares that fraction with 0.5, and the sign and the mode's tie rule are
 * applied afterwards. Neither shortcut is exact: floor(v + 0.5) gives 1 for the largest double
 * below 0.5, and for v < 0 the fraction v - floor(v) can round (-0.49999999999999994 - (-1) gives
 * 0.5, a false tie). The rounded value lies in [lo, hi].
 *
 * mbd_d2q_wrap_<mode>(v, w, is_signed): NaN -> 0; +inf / -inf -> the largest / smallest value of
 * the w-bit type (signed if is_signed != 0), as fixpt.quantize saturates infinities even with
 * wrap; otherwise v rounded with the mode, then wrapped modulo 2^w like mbd_wrap_s_i64 /
 * mbd_wrap_u_i64. Preconditions: 2 <= w <= 32 signed, 1 <= w <= 32 unsigned.
 * How: |v| < 2^53 is rounded by mbd_d2q_<mode>(v, -2^53, 2^53) (exact in double again); a
 * double with |v| >= 2^53 is an integer already. fmod of that integer by 2^32 is exact (fmod
 * always is) and congruent to it modulo 2^32, hence modulo 2^w, and below 2^32 in magnitude,
 * so it converts to int64_t exactly and is then wrapped to w bits.
 * ============================================================================================= */
#if MBD_USE_FLOAT
#include <math.h>

/* The double helpers need a binary64 double (53-bit significand): refuse a double that is not
 * 8 bytes (avr-gcc's 32-bit double) at compile time. */
typedef char mbd_fixpt_double_must_be_64_bits[(sizeof(double) == 8) ? 1 : -1];

/* fixpt.quantize, floor: floor(v) saturated to [lo, hi]; NaN -> 0. */
static inline int64_t mbd_d2q_floor(double v, int64_t lo, int64_t hi)
{
    if (isnan(v)) {
        return 0;
    }
    if (v <= (double)lo) {
        return lo;
    }
    if (v >= (double)hi) {
        return hi;
    }
    return (int64_t)floor(v);
}

/* fixpt.quantize, ceiling: ceil(v) saturated to [lo, hi]; NaN -> 0. */
static inline int64_t mbd_d2q_ceiling(double v, int64_t lo, int64_t hi)
{
    if (isnan(v)) {
        return 0;
    }
    if (v <= (double)lo) {
        return lo;
    }
    if (v >= (double)hi) {
        return hi;
    }
    return (int64_t)ceil(v);
}

/* fixpt.quantize, zero: trunc(v) saturated to [lo, hi]; NaN -> 0. (The conversion to an
 * integer type truncates toward zero, and lo < v < hi is in range.) */
static inline int64_t mbd_d2q_zero(double v, int64_t lo, int64_t hi)
{
    if (isnan(v)) {
        return 0;
    }
    if (v <= (double)lo) {
        return lo;
    }
    if (v >= (double)hi) {
        return hi;
    }
    return (int64_t)v;
}

/* fixpt.quantize, nearest: v to the nearest integer, ties toward +inf, saturated to [lo, hi];
 * NaN -> 0. (On |v|: a tie goes up for v > 0 and toward zero for v < 0.) */
static inline int64_t mbd_d2q_nearest(double v, int64_t lo, int64_t hi)
{
    double a;
    double fa;
    double frac;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (v <= (double)lo) {
        return lo;
    }
    if (v >= (double)hi) {
        return hi;
    }
    a = v < 0.0 ? -v : v;
    fa = floor(a);
    frac = a - fa;
    m = (int64_t)fa;
    if (v < 0.0) {
        return -(m + ((frac > 0.5) ? 1 : 0));
    }
    return m + ((frac >= 0.5) ? 1 : 0);
}

/* fixpt.quantize, round: v to the nearest integer, ties away from zero, saturated to [lo, hi];
 * NaN -> 0. */
static inline int64_t mbd_d2q_round(double v, int64_t lo, int64_t hi)
{
    double a;
    double fa;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (v <= (double)lo) {
        return lo;
    }
    if (v >= (double)hi) {
        return hi;
    }
    a = v < 0.0 ? -v : v;
    fa = floor(a);
    m = (int64_t)fa + ((a - fa >= 0.5) ? 1 : 0);
    return v < 0.0 ? -m : m;
}

/* fixpt.quantize, convergent: v to the nearest integer, ties to even, saturated to [lo, hi];
 * NaN -> 0. */
static inline int64_t mbd_d2q_convergent(double v, int64_t lo, int64_t hi)
{
    double a;
    double fa;
    double frac;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (v <= (double)lo) {
        return lo;
    }
    if (v >= (double)hi) {
        return hi;
    }
    a = v < 0.0 ? -v : v;
    fa = floor(a);
    frac = a - fa;
    m = (int64_t)fa;
    m += (frac > 0.5 || (frac == 0.5 && m % 2 != 0)) ? 1 : 0;
    return v < 0.0 ? -m : m;
}

/* fixpt.quantize(v, w-bit type, floor, wrap); see the section comment. */
static inline int64_t mbd_d2q_wrap_floor(double v, unsigned w, int is_signed)
{
    double r;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (isinf(v)) {
        if (is_signed) {
            return v > 0.0 ? ((int64_t)1 << (w - 1u)) - 1 : -((int64_t)1 << (w - 1u));
        }
        return v > 0.0 ? ((int64_t)1 << w) - 1 : 0;
    }
    r = (v > -9007199254740992.0 && v < 9007199254740992.0)
        ? (double)mbd_d2q_floor(v, -INT64_C(9007199254740992), INT64_C(9007199254740992)) : v;
    m = (int64_t)fmod(r, 4294967296.0);
    return is_signed ? mbd_wrap_s_i64(m, w) : mbd_wrap_u_i64(m, w);
}

/* fixpt.quantize(v, w-bit type, ceiling, wrap); see the section comment. */
static inline int64_t mbd_d2q_wrap_ceiling(double v, unsigned w, int is_signed)
{
    double r;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (isinf(v)) {
        if (is_signed) {
            return v > 0.0 ? ((int64_t)1 << (w - 1u)) - 1 : -((int64_t)1 << (w - 1u));
        }
        return v > 0.0 ? ((int64_t)1 << w) - 1 : 0;
    }
    r = (v > -9007199254740992.0 && v < 9007199254740992.0)
        ? (double)mbd_d2q_ceiling(v, -INT64_C(9007199254740992), INT64_C(9007199254740992)) : v;
    m = (int64_t)fmod(r, 4294967296.0);
    return is_signed ? mbd_wrap_s_i64(m, w) : mbd_wrap_u_i64(m, w);
}

/* fixpt.quantize(v, w-bit type, zero, wrap); see the section comment. */
static inline int64_t mbd_d2q_wrap_zero(double v, unsigned w, int is_signed)
{
    double r;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (isinf(v)) {
        if (is_signed) {
            return v > 0.0 ? ((int64_t)1 << (w - 1u)) - 1 : -((int64_t)1 << (w - 1u));
        }
        return v > 0.0 ? ((int64_t)1 << w) - 1 : 0;
    }
    r = (v > -9007199254740992.0 && v < 9007199254740992.0)
        ? (double)mbd_d2q_zero(v, -INT64_C(9007199254740992), INT64_C(9007199254740992)) : v;
    m = (int64_t)fmod(r, 4294967296.0);
    return is_signed ? mbd_wrap_s_i64(m, w) : mbd_wrap_u_i64(m, w);
}

/* fixpt.quantize(v, w-bit type, nearest, wrap); see the section comment. */
static inline int64_t mbd_d2q_wrap_nearest(double v, unsigned w, int is_signed)
{
    double r;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (isinf(v)) {
        if (is_signed) {
            return v > 0.0 ? ((int64_t)1 << (w - 1u)) - 1 : -((int64_t)1 << (w - 1u));
        }
        return v > 0.0 ? ((int64_t)1 << w) - 1 : 0;
    }
    r = (v > -9007199254740992.0 && v < 9007199254740992.0)
        ? (double)mbd_d2q_nearest(v, -INT64_C(9007199254740992), INT64_C(9007199254740992)) : v;
    m = (int64_t)fmod(r, 4294967296.0);
    return is_signed ? mbd_wrap_s_i64(m, w) : mbd_wrap_u_i64(m, w);
}

/* fixpt.quantize(v, w-bit type, round, wrap); see the section comment. */
static inline int64_t mbd_d2q_wrap_round(double v, unsigned w, int is_signed)
{
    double r;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (isinf(v)) {
        if (is_signed) {
            return v > 0.0 ? ((int64_t)1 << (w - 1u)) - 1 : -((int64_t)1 << (w - 1u));
        }
        return v > 0.0 ? ((int64_t)1 << w) - 1 : 0;
    }
    r = (v > -9007199254740992.0 && v < 9007199254740992.0)
        ? (double)mbd_d2q_round(v, -INT64_C(9007199254740992), INT64_C(9007199254740992)) : v;
    m = (int64_t)fmod(r, 4294967296.0);
    return is_signed ? mbd_wrap_s_i64(m, w) : mbd_wrap_u_i64(m, w);
}

/* fixpt.quantize(v, w-bit type, convergent, wrap); see the section comment. */
static inline int64_t mbd_d2q_wrap_convergent(double v, unsigned w, int is_signed)
{
    double r;
    int64_t m;
    if (isnan(v)) {
        return 0;
    }
    if (isinf(v)) {
        if (is_signed) {
            return v > 0.0 ? ((int64_t)1 << (w - 1u)) - 1 : -((int64_t)1 << (w - 1u));
        }
        return v > 0.0 ? ((int64_t)1 << w) - 1 : 0;
    }
    r = (v > -9007199254740992.0 && v < 9007199254740992.0)
        ? (double)mbd_d2q_convergent(v, -INT64_C(9007199254740992), INT64_C(9007199254740992))
        : v;
    m = (int64_t)fmod(r, 4294967296.0);
    return is_signed ? mbd_wrap_s_i64(m, w) : mbd_wrap_u_i64(m, w);
}

#endif /* MBD_USE_FLOAT */

#endif /* MBD_FIXPT_H */
