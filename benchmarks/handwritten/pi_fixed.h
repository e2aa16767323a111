#ifndef PI_FIXED_H
#define PI_FIXED_H
#include <stdint.h>

typedef struct {
    int32_t xi;       /* integrator, sfix32_En24 */
} pi_state_t;

typedef struct {
    uint16_t kp;      /* 0.5 in ufix16_En16 */
    uint16_t ki_ts;   /* 0.001 in ufix16_En25 */
    uint16_t kb_ts;   /* 0.02 in ufix16_En21 */
} pi_cal_t;

void pi_step(pi_state_t *s, const pi_cal_t *cal, int16_t v_ref, int16_t v, int16_t *u);

#endif
