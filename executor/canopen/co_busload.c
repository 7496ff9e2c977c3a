/*
 * co_busload.c -- worst-case bus load of the PDO plan (see co_busload.h).
 */
#include "co_busload.h"

#include "co_frame.h"

void co_bus_plan_default(co_bus_plan *p)
{
    p->nodes = 3;
    p->axes = 2;
    p->sync_hz = 500;
    p->velocity_offset = 0;
    p->status_every_sync = 0;
    p->status_inhibit_ms = 10;
    p->control_inhibit_ms = 10;
    p->emcy_inhibit_ms = 10;
    p->hb_ms = 100;
}

/* Bits per SYNC period, and bits per second independent of the SYNC rate. */
static void split(const co_bus_plan *p, co_bus_parts *x, double hz)
{
    double n = p->nodes;
    uint8_t pos_bytes = (uint8_t)(4u * p->axes), word_bytes = (uint8_t)(2u * p->axes);
    x->sync = hz * co_frame_bits(0);
    x->rpdo_target = hz * n * co_frame_bits(pos_bytes);
    x->tpdo_position = hz * n * co_frame_bits(pos_bytes);
    x->rpdo_velocity = p->velocity_offset ? hz * n * co_frame_bits(pos_bytes) : 0.0;
    x->tpdo_status = p->status_every_sync ? hz * n * co_frame_bits(word_bytes)
                                          : 1000.0 / p->status_inhibit_ms * n * co_frame_bits(word_bytes);
    x->rpdo_control = 1000.0 / p->control_inhibit_ms * n * co_frame_bits(word_bytes);
    x->emcy = 1000.0 / p->emcy_inhibit_ms * n * co_frame_bits(8);
    x->heartbeat = 1000.0 / p->hb_ms * (n + 1.0) * co_frame_bits(1);   /* the drives and the master */
    x->total = x->sync + x->rpdo_target + x->tpdo_position + x->rpdo_velocity + x->tpdo_status + x->rpdo_control +
               x->emcy + x->heartbeat;
}

double co_bus_load(const co_bus_plan *p, uint32_t bitrate, co_bus_parts *parts)
{
    co_bus_parts x;
    if (!bitrate || !p->status_inhibit_ms || !p->control_inhibit_ms || !p->emcy_inhibit_ms || !p->hb_ms) return -1.0;
    split(p, &x, (double)p->sync_hz);
    if (parts) *parts = x;
    return x.total / (double)bitrate;
}

uint32_t co_bus_max_rate(const co_bus_plan *p, uint32_t bitrate, double limit)
{
    co_bus_parts at0, at1;
    if (!bitrate || !p->status_inhibit_ms || !p->control_inhibit_ms || !p->emcy_inhibit_ms || !p->hb_ms) return 0;
    split(p, &at0, 0.0);
    split(p, &at1, 1.0);
    double per_hz = at1.total - at0.total, room = limit * (double)bitrate - at0.total;
    if (room <= 0.0 || per_hz <= 0.0) return 0;
    return (uint32_t)(room / per_hz);
}
