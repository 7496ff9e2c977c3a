/* vsa_follow.c -- command history and following window; see vsa_follow.h. */
#include "vsa_follow.h"

#include <stddef.h>

int32_t vsa_follow_window(int32_t floor, uint32_t periods, float cmd_period_s, float peak_speed)
{
    if (floor < 0) floor = 0;
    float v = (peak_speed == peak_speed && peak_speed > 0.0f) ? peak_speed : 0.0f;
    float w = (float)floor + (float)periods * cmd_period_s * v;
    if (!(w < 2147483520.0f)) return INT32_MAX;
    int32_t r = (int32_t)w;
    return (r < floor) ? floor : r;
}
