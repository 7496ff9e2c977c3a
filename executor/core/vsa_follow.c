/* vsa_follow.c -- command history and following window; see vsa_follow.h. */
#include "vsa_follow.h"

#include <stddef.h>

void vsa_follow_forget(vsa_follow_history *h) { h->count = 0u; }

void vsa_follow_push(vsa_follow_history *h, const int32_t pos[VSA_NUM_CHANNELS])
{
    h->newest = (h->newest + 1u) % VSA_FOLLOW_HISTORY;
    VSA_UNROLL
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++) h->cmd[h->newest][c] = pos[c];
    if (h->count < VSA_FOLLOW_HISTORY) h->count++;
    h->seq++;
}

int32_t vsa_follow_window(int32_t floor, uint32_t periods, float cmd_period_s, float peak_speed)
{
    if (floor < 0) floor = 0;
    float v = (peak_speed == peak_speed && peak_speed > 0.0f) ? peak_speed : 0.0f;
    float w = (float)floor + (float)periods * cmd_period_s * v;
    if (!(w < 2147483520.0f)) return INT32_MAX;
    int32_t r = (int32_t)w;
    return (r < floor) ? floor : r;
}
