/*
 * co_device.h -- the communication side of a CANopen device (CiA 301): NMT
 * slave (boot-up, pre-operational, operational, stopped, reset node, reset
 * communication), SDO server, heartbeat producer, heartbeat consumer of the
 * master (0x1016:01), EMCY producer with inhibit time (0x1015), RPDOs
 * (synchronous: applied at the next SYNC; event-driven: at once; deadline
 * monitoring by the RPDO event timer 0x14xx:05) and TPDOs (synchronous every
 * n-th SYNC, or event-driven on change with inhibit time 0x18xx:03 and event
 * timer 0x18xx:05), all configured through the object dictionary.
 *
 * The application (firmware_sim/drive.c: the CiA 402 drive) owns the
 * dictionary's process data: it reads the targets after a SYNC event, writes
 * the actual values, then asks for the synchronous TPDOs. The caller sends the
 * frames the device queues. Time is the caller's monotonic clock in
 * microseconds. No allocation; each call is constant time (bounded by the four
 * PDOs of each direction and one frame in).
 */
#ifndef CO_DEVICE_H
#define CO_DEVICE_H

#include <stdint.h>

#include "co_frame.h"
#include "co_od.h"
#include "co_pdo.h"
#include "co_sdo.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CO_DEV_PDOS 4u
#define CO_NMT_INITIALISING 0xFFu   /* internal: before the boot-up message left */

/* Events co_device_on_frame / co_device_poll report (OR-ed). */
#define CO_DEV_EV_SYNC        0x01u  /* a SYNC in OPERATIONAL: synchronous RPDOs are in the dictionary */
#define CO_DEV_EV_NMT         0x02u  /* the NMT state changed */
#define CO_DEV_EV_RESET_APP   0x04u  /* reset node: the application restarts (dictionary at defaults) */
#define CO_DEV_EV_WRITE       0x08u  /* an SDO write or an event-driven RPDO changed the dictionary */
#define CO_DEV_EV_RPDO_TIMEOUT 0x10u /* an RPDO missed its deadline (0x14xx:05): EMCY 0x8250 is the app's */
#define CO_DEV_EV_HB_LOST     0x20u  /* the master's heartbeat was not seen within 0x1016:01 */
#define CO_DEV_EV_PDO_LENGTH  0x40u  /* an RPDO shorter than its map arrived (not processed) */

typedef struct {
    uint8_t  node;
    uint8_t  nmt;                   /* CO_NMT_* or CO_NMT_INITIALISING */
    co_od   *od;
    co_sdo_server sdo;
    co_sdo_check_fn app_check;      /* application's veto on SDO writes (may be NULL) */
    void    *app_ctx;
    co_pdo_map rmap[CO_DEV_PDOS], tmap[CO_DEV_PDOS];
    uint8_t  rpdo_pending[CO_DEV_PDOS];
    uint32_t rpdo_vals[CO_DEV_PDOS][CO_PDO_MAX_OBJECTS];
    uint64_t rpdo_last_us[CO_DEV_PDOS];
    uint8_t  rpdo_seen[CO_DEV_PDOS], rpdo_late[CO_DEV_PDOS];
    uint32_t tpdo_last[CO_DEV_PDOS][CO_PDO_MAX_OBJECTS];
    uint8_t  tpdo_sent[CO_DEV_PDOS];
    uint64_t tpdo_last_us[CO_DEV_PDOS];
    uint8_t  sync_count;            /* SYNCs since the last "every n-th" TPDO */
    uint64_t hb_next_us;
    uint64_t master_hb_us;
    uint8_t  master_hb_seen, master_hb_lost;
    uint64_t emcy_last_us;
    uint8_t  emcy_pending;
    co_emcy  emcy_next;
    /* counters (only go up) */
    uint32_t syncs, rpdos, rpdo_bad, tpdos, hbs, emcys, nmt_cmds, resets;
} co_device;

/* Initialise node `node` (1..127) over a sorted dictionary holding at least the
 * communication objects it uses (0x1017, 0x1400.., 0x1600.., 0x1800..,
 * 0x1A00..; missing ones mean "not used"). State: initialising; the first
 * co_device_poll sends the boot-up message and enters PRE-OPERATIONAL. */
void co_device_init(co_device *d, uint8_t node, co_od *od, co_sdo_check_fn app_check, void *app_ctx);
/* Feed one received frame. Handles NMT (to this node or all), SYNC, RPDOs,
 * SDO requests, the master's heartbeat; ignores the rest. Returns events. */
unsigned co_device_on_frame(co_device *d, const co_frame *f, uint64_t now_us, co_txq *q);
/* Timers: boot-up, heartbeat, event TPDOs, RPDO deadlines, the master's
 * heartbeat, SDO segment timeout, a pending EMCY. Returns events. */
unsigned co_device_poll(co_device *d, uint64_t now_us, co_txq *q);
/* After the application handled CO_DEV_EV_SYNC: queue the synchronous TPDOs
 * from the dictionary's current values. */
void co_device_sync_tpdos(co_device *d, uint64_t now_us, co_txq *q);
/* Send (or, within the inhibit time 0x1015, hold the latest for later) an EMCY
 * with the error register reg (also stored in 0x1001). Not sent in STOPPED. */
void co_device_emcy(co_device *d, uint16_t code, uint8_t reg, uint8_t axis, uint64_t now_us, co_txq *q);
/* The application leaves OPERATIONAL by itself (an internal error): NMT state
 * to PRE-OPERATIONAL, reported by the next heartbeat. */
void co_device_enter_preop(co_device *d);

#ifdef __cplusplus
}
#endif
#endif /* CO_DEVICE_H */
