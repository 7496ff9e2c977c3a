/*
 * co_busload.h -- worst-case bus load of the PDO plan (executor/protocol/
 * PROTOCOL.md "Bus load"): every frame counted at its worst-case length
 * (co_frame_bits: 55 + 10 * dlc bits), cyclic frames at their rate, event
 * frames at the highest rate their inhibit time allows, heartbeats at their
 * producer time. The same sizes and rates are in executor/protocol/vsa.dbc
 * (GenMsgCycleTime, GenMsgDelayTime); tests/canopen/test_dbc.py checks the two
 * agree. Pure functions, constant time.
 */
#ifndef CO_BUSLOAD_H
#define CO_BUSLOAD_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint8_t  nodes;              /* drives on the bus (default 3) */
    uint8_t  axes;               /* CiA 402 axes per drive, 1 or 2 (default 2) */
    uint32_t sync_hz;            /* SYNC = command rate (default 500) */
    uint8_t  velocity_offset;    /* RPDO3 (0x60B1 per axis) every SYNC (default 0) */
    uint8_t  status_every_sync;  /* TPDO2 (statusword) every SYNC instead of on change (default 0) */
    uint16_t status_inhibit_ms;  /* TPDO2 on change: inhibit time (default 10) */
    uint16_t control_inhibit_ms; /* RPDO2 (controlword) on change: the master's spacing (default 10) */
    uint16_t emcy_inhibit_ms;    /* EMCY inhibit time 0x1015 (default 10) */
    uint16_t hb_ms;              /* heartbeat producer time of the drives and the master (default 100) */
} co_bus_plan;

/* Bits per second of each part of the plan. */
typedef struct {
    double sync, rpdo_target, rpdo_velocity, tpdo_position, tpdo_status, rpdo_control, emcy, heartbeat, total;
} co_bus_parts;

/* The defaults listed in co_bus_plan (PROTOCOL.md "PDO plan"). */
void co_bus_plan_default(co_bus_plan *p);
/* Worst-case load as a fraction of bitrate; parts (may be NULL) receives the
 * bit rates. Returns -1 for bitrate 0 or a zero inhibit/heartbeat time. */
double co_bus_load(const co_bus_plan *p, uint32_t bitrate, co_bus_parts *parts);
/* The highest SYNC rate (Hz) at which the plan stays at or below `limit`
 * (a fraction, e.g. 0.6) of bitrate; 0 if none. */
uint32_t co_bus_max_rate(const co_bus_plan *p, uint32_t bitrate, double limit);

#ifdef __cplusplus
}
#endif
#endif /* CO_BUSLOAD_H */
