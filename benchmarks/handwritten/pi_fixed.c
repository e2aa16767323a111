/*
 * A hand-written fixed-point PI with back-calculation anti-windup: the baseline of
 * benchmarks/codegen_efficiency.py. It is what a careful engineer writes for the cruise
 * controller of models/cruise_control.py, with the same types and the same saturation:
 *
 *   v_ref, v, e : sfix16_En8        throttle u : sfix16_En14
 *   accumulator and integrator : sfix32_En24 (saturating)
 *   kp : ufix16_En16, ki*Ts : ufix16_En25, kaw*Ts : ufix16_En21
 *
 *   e = sat16(v_ref - v);  p = kp*e;  un = sat32(p + xi);  us = clamp(un, 0, 1.0)
 *   u = sat16(us >> 10)  (floor);  xi = sat32(xi + sat32((ki*e >> 9) + (kaw*sat32(us - un) >> 21)))
 *
 * Right shifts of negative values are arithmetic on the targets this runs on (documented).
 */
#include <stdint.h>
#include "pi_fixed.h"

static int32_t sat32(int64_t x)
{
    return (int32_t)(x > INT32_MAX ? INT32_MAX : (x < INT32_MIN ? INT32_MIN : x));
}

void pi_step(pi_state_t *s, const pi_cal_t *cal, int16_t v_ref, int16_t v, int16_t *u)
{
    int32_t e = (int32_t)v_ref - (int32_t)v;
    int32_t un;
    int32_t us;
    int32_t shifted;
    e = e > INT16_MAX ? INT16_MAX : (e < INT16_MIN ? INT16_MIN : e);
    un = sat32((int64_t)((int32_t)cal->kp * e) + s->xi);
    us = un < 0 ? 0 : (un > (INT32_C(1) << 24) ? (INT32_C(1) << 24) : un);  /* clamp to [0, 1.0] */
    shifted = us >> 10;                                                        /* En24 -> En14 */
    *u = (int16_t)(shifted > INT16_MAX ? INT16_MAX : shifted);
    s->xi = sat32((int64_t)s->xi + sat32((int64_t)(((int32_t)cal->ki_ts * e) >> 9)
                                         + (((int64_t)cal->kb_ts * sat32((int64_t)us - un)) >> 21)));
}
