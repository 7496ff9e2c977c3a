/*
 * co_master.h -- the CANopen master of a set of CiA 402 drives in cyclic
 * synchronous position mode (executor/protocol/PROTOCOL.md): NMT master and
 * SYNC producer, SDO client that configures every drive and reads each value
 * back before anything is enabled, heartbeat producer for itself and consumer
 * of every drive, EMCY consumer, and the CiA 402 sequencer of every axis
 * (controlword out, statusword in).
 *
 * Portable C11: no allocation, no OS calls, no stdio, no global state. Every
 * call does a bounded amount of work (at most one frame in, a few frames out
 * per node; CO_MASTER_MAX_NODES nodes), so it fits a hard real-time loop. The
 * caller owns the clock (monotonic microseconds), the CAN driver and all
 * memory. Thread safety: none; one thread owns a co_master.
 *
 * Usage (the Linux runtime does exactly this, executor/linux/can_io.c):
 *
 *     co_master m;
 *     co_master_config cfg;
 *     co_master_config_default(&cfg);          // then set nodes, SYNC period, ...
 *     if (co_master_init(&m, &cfg)) ...        // refuses a configuration it cannot send
 *     co_txq q;  co_txq_init(&q);
 *     co_master_start(&m, now_us(), &q);       // NMT reset communication to every node
 *     for (;;) {                               // every tick (e.g. 1 ms)
 *         co_frame f;  int own;
 *         while (driver_receive(&f, &own))     // own: our own frame echoed by the driver
 *             co_master_on_frame(&m, &f, own, now_us(), &q, &k);
 *         co_master_poll(&m, now_us(), &q);    // timers, SDO steps, heartbeat, controlwords
 *         while (co_txq_pop(&q, &f)) driver_send(&f);
 *         if (co_master_started(&m) != 0) break;   // 1 all OPERATIONAL, -1 a node failed
 *     }
 *     // then once per command period:
 *     co_frame s;  co_master_sync_frame(&s);  driver_send(&s);  co_master_sync_sent(&m, echo_lost);
 *     ... receive, poll as above, compute ...
 *     co_master_want(&m, k, axis, CO402_WANT_ENABLED);
 *     co_master_targets(&m, k, pos_counts, vel_counts, &q);   // RPDO1 (+ RPDO3): take effect at the next SYNC
 *
 * Start sequence of one node (co_master_start): NMT reset communication, wait
 * for its boot-up message (resent every 500 ms, cfg.boot_timeout_ms in all);
 * then the configuration steps in order, each an SDO write followed by an SDO
 * read of the same entry that must return what was written, or a read checked
 * against what the profile needs (the list: co_master_step_at, PROTOCOL.md
 * "Start-up"); then NMT start, confirmed by an OPERATIONAL heartbeat or any
 * PDO of the node (PDOs exist only in OPERATIONAL). A refused write (SDO
 * abort), a wrong read-back, a missing answer (two attempts of
 * cfg.sdo_timeout_us) or a missing confirmation fails the node (phase FAILED,
 * fail_* name the object, the value and the abort code). So does a third SDO
 * answer that belongs to no request: two devices answer as this node (the
 * first steps only read, so that is seen before anything is written). Nodes
 * are configured in parallel, each on its own SDO channel.
 *
 * Feedback numbering: SYNC carries no counter (DLC 0). The master counts the
 * SYNCs it sent; a drive's TPDO1 belongs to the last SYNC before it on the bus.
 * With cfg.own_echo the caller feeds our own SYNC back as it comes off the bus
 * (own = 1, in bus order with the drives' frames: CAN_RAW_RECV_OWN_MSGS, the
 * loop transport's echo), so the number is exact whenever the loop reads;
 * a drive that answers k SYNCs late (after the next ones) shows as k intervals
 * without its TPDO1 and one with up to k + 1: the newest is taken (LATE),
 * whereas a TPDO1 beyond that is a second node with its id (DUPLICATE); the
 * SYNCs a drive missed stay to its credit (up to CO_MASTER_STALL_CARRY of them
 * carried from interval to interval, CO_MASTER_LATE_CARRY once it has answered
 * once an interval for a while) until it catches up, so a drive that
 * stays one SYNC behind for a while and then answers two in one interval is
 * late, not a second node; before a drive's first TPDO1 the SYNCs echoed
 * before it count as missed (up to CO_MASTER_STALL_CARRY): its first answer
 * may be to SYNC 1 and come after SYNC 2;
 * co_master_sync_sent(echo_lost = 1) says an echo will not come, and TPDO1s
 * are then reported STALE until the next echo. Without own_echo the number is
 * that of the last SYNC sent when the TPDO1 is read.
 *
 * Fault causes per node (co_master_node.faults, each active while its cause
 * lasts): NMT (the node left OPERATIONAL: its heartbeat says so, or it booted),
 * HEARTBEAT (none within cfg.hb_timeout_ms), EMCY (an error code; cleared by
 * the error-reset EMCY 0x0000 or by a fault reset once no axis is in Fault),
 * AXIS (an axis in Fault or Fault reaction active), CONFIG / BOOT (the start or
 * a re-configuration failed). co_master_fault_reset is the drive-side reset:
 * one fault-reset edge (controlword bit 7) per axis in Fault, and a node that
 * left OPERATIONAL or failed is configured and started again. A Fault is never
 * left by an enable request: only by co_master_fault_reset.
 */
#ifndef CO_MASTER_H
#define CO_MASTER_H

#include <stdint.h>

#include "co_402.h"
#include "co_config.h"
#include "co_frame.h"
#include "co_sdo.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CO_MASTER_AXES 2u            /* axes per drive the master handles at most (axis 2 at +0x800) */
#define CO_MASTER_NMT_UNKNOWN 0xFFu  /* co_master_node.nmt before the first heartbeat */
/* Missed SYNCs a drive keeps to its credit from one interval to the next: it may
 * catch up that many late answers later (a lost TPDO1 also counts: so a second
 * node is masked for at most this many of its extra frames). Up to
 * CO_MASTER_STALL_CARRY while the drive has not answered once an interval for
 * CO_MASTER_STEADY_INTERVALS: the firmware simulator in the HIL VM beside two
 * CPU hogs stalled for up to 12 SYNCs, all three drives at once, and caught up in
 * bursts over the next intervals (tests/hil/README.md); then CO_MASTER_LATE_CARRY,
 * the bound on a duplicate appearing on a steady bus. */
#define CO_MASTER_LATE_CARRY 4u
#define CO_MASTER_STALL_CARRY 32u
#define CO_MASTER_STEADY_INTERVALS 16u

typedef struct {
    uint8_t  master_id;             /* our node id: heartbeat 0x700 + id (default 127) */
    uint8_t  n_nodes;               /* drives, 1..CO_MASTER_MAX_NODES (default 3) */
    uint8_t  node_id[CO_MASTER_MAX_NODES]; /* their node ids, 1..127, distinct (default 1, 2, 3) */
    uint8_t  axes;                  /* CiA 402 axes per drive, 1 or 2 (default 2) */
    uint32_t sync_us;               /* SYNC period = command period, us: 0x1006, 0x60C2 (default 2000) */
    uint16_t hb_ms;                 /* heartbeat producer time of the master and the drives, 0x1017 (100) */
    uint16_t hb_timeout_ms;         /* heartbeat consumer time both ways: 0x1016:01 and ours (300) */
    uint16_t rpdo_timeout_ms;       /* RPDO1 deadline in the drives, 0x1400:05; 0 = off (50) */
    uint16_t status_inhibit_100us;  /* TPDO2 (statusword) inhibit time, 0x1801:03 (100 = 10 ms) */
    uint16_t status_timer_ms;       /* TPDO2 event timer 0x1801:05; also our controlword refresh (100) */
    uint16_t control_min_ms;        /* least spacing of our RPDO2 (controlword) frames (10) */
    uint16_t emcy_inhibit_100us;    /* EMCY inhibit time 0x1015 (100 = 10 ms) */
    uint8_t  velocity_offset;       /* 1: RPDO3 with 0x60B1 every SYNC (default 0) */
    uint32_t follow_window;         /* following error window 0x6065, counts (50066 = 0.3 rad) */
    uint16_t follow_timeout_ms;     /* following error time out 0x6066, ms (10) */
    uint32_t qs_decel;              /* quick stop deceleration 0x6085, counts/s^2 (16688605 = 100 rad/s^2) */
    uint32_t gear_motor, gear_shaft;/* gear ratio 0x6091:01/:02, motor / shaft revolutions (1, 1) */
    uint32_t feed;                  /* feed constant 0x6092:01 per shaft revolution (:02 = 1), counts (2^20) */
    uint16_t boot_timeout_ms;       /* boot-up wait, also the NMT start confirmation wait (2000) */
    uint32_t sdo_timeout_us;        /* one SDO answer (250000); a timed-out step is tried twice */
    uint8_t  own_echo;              /* 1: the caller feeds our own SYNC back (own = 1); see above (1) */
} co_master_config;

/* Phases of one node. */
typedef enum {
    CO_MN_IDLE = 0,       /* not started */
    CO_MN_BOOT,           /* reset communication sent, waiting for the boot-up message */
    CO_MN_CONFIG,         /* SDO configuration under way (step, reading) */
    CO_MN_STARTING,       /* NMT start sent, waiting for an OPERATIONAL heartbeat or a PDO */
    CO_MN_OPERATIONAL,    /* configured and started */
    CO_MN_FAILED          /* the start failed: fail_* say why */
} co_mn_phase;

/* Fault causes (co_master_node.faults). */
#define CO_MF_BOOT      0x01u   /* no boot-up message within boot_timeout_ms */
#define CO_MF_CONFIG    0x02u   /* a configuration step was refused, read back wrong, or not answered */
#define CO_MF_NMT       0x04u   /* the node left OPERATIONAL */
#define CO_MF_HEARTBEAT 0x08u   /* no heartbeat within hb_timeout_ms */
#define CO_MF_EMCY      0x10u   /* an EMCY with an error code */
#define CO_MF_AXIS      0x20u   /* an axis in Fault or Fault reaction active */

/* Why a start failed (co_master_node.fail). */
typedef enum {
    CO_MFAIL_NONE = 0,
    CO_MFAIL_NO_BOOT,     /* no boot-up message */
    CO_MFAIL_ABORT,       /* the drive refused a step: fail_code is its SDO abort code */
    CO_MFAIL_TIMEOUT,     /* no SDO answer (twice) */
    CO_MFAIL_PROTOCOL,    /* an SDO answer that does not fit the request: fail_code our abort code */
    CO_MFAIL_READBACK,    /* read back fail_value after writing fail_expected */
    CO_MFAIL_CHECK,       /* read fail_value where (value & mask) must be fail_expected (device type, CSP) */
    CO_MFAIL_NO_START,    /* NMT start not confirmed */
    CO_MFAIL_DUPLICATE    /* SDO requests answered twice: two devices with this node id */
} co_mfail;

/* Events (co_master_node.events, OR-ed until co_master_take_events). */
#define CO_ME_NMT      0x01u    /* the NMT state in the heartbeat changed (nmt) */
#define CO_ME_STATE    0x02u    /* a CiA 402 state changed (state[]) */
#define CO_ME_EMCY     0x04u    /* an EMCY arrived (emcy) */
#define CO_ME_HB_LOST  0x08u    /* the heartbeat stopped */
#define CO_ME_HB_BACK  0x10u    /* it came back */
#define CO_ME_BOOT     0x20u    /* a boot-up message */
#define CO_ME_FAILED   0x40u    /* the start or a re-configuration failed (fail_*) */
#define CO_ME_STARTED  0x80u    /* the node is OPERATIONAL (again) */

/* One configuration step (the list is the same for every node). */
typedef struct {
    uint16_t index;
    uint8_t  sub;
    uint8_t  size;      /* bytes on the bus: 1, 2 or 4 */
    uint8_t  check;     /* 0: write value, read it back; 1: read, require (v & mask) == value */
    uint8_t  add_node;  /* the value is a COB-ID: + the node id */
    uint32_t value;     /* raw little-endian value (signed types as their bit pattern) */
    uint32_t mask;      /* check: the bits compared */
} co_mstep;

typedef struct {
    uint8_t  id;                    /* node id */
    uint8_t  phase;                 /* co_mn_phase */
    uint8_t  nmt;                   /* NMT state of the last heartbeat, CO_MASTER_NMT_UNKNOWN before one */
    uint8_t  state[CO_MASTER_AXES]; /* co402_state from the statusword (CO402_UNKNOWN before one) */
    uint16_t statusword[CO_MASTER_AXES];
    uint16_t controlword[CO_MASTER_AXES];   /* the last we sent */
    uint8_t  want[CO_MASTER_AXES];  /* co402_want */
    uint8_t  reset_req[CO_MASTER_AXES];     /* a fault reset edge is to be sent */
    uint8_t  cw_sent;               /* an RPDO2 went out since OPERATIONAL */
    uint32_t faults;                /* CO_MF_* active */
    uint32_t events;                /* CO_ME_* not yet taken */
    co_emcy  emcy;                  /* the last EMCY (code 0x0000: none, or an error reset) */
    int32_t  pos[CO_MASTER_AXES];   /* position actual values of the last TPDO1, counts */
    uint32_t pos_sync;              /* the SYNC number (co_master.sync_echoed) that TPDO1 belongs to */
    uint8_t  pos_seen;
    uint8_t  pos_late;              /* SYNCs the node has not answered yet (missed intervals, up to
                                     * CO_MASTER_LATE_CARRY or _STALL_CARRY carried on): as many more
                                     * TPDO1 in one interval are late answers */
    uint8_t  in_interval;           /* TPDO1 taken in the interval of pos_sync */
    uint8_t  steady;                /* intervals in a row with exactly one TPDO1, up to 255 */
    /* start sequence */
    uint8_t  step;                  /* configuration step (CONFIG) */
    uint8_t  reading;               /* 1: the read-back of the step is under way */
    uint8_t  attempt;               /* attempts of the current SDO transfer */
    uint8_t  boot_seen;
    uint64_t since_us;              /* phase entered / last request (BOOT: the last reset sent) */
    uint64_t phase_us;              /* phase entered */
    uint64_t hb_us;                 /* last heartbeat */
    uint64_t cw_us;                 /* last RPDO2 */
    co_sdo_client sdo;
    uint8_t  sdo_extra;             /* SDO answers beyond one per request in this configuration */
    uint8_t  fail;                  /* co_mfail */
    uint16_t fail_index;
    uint8_t  fail_sub;
    uint32_t fail_code, fail_value, fail_expected;
    /* counters (only go up) */
    uint32_t hbs, emcys, tpdo_pos, tpdo_status, boots, configs, resets;
} co_master_node;

typedef struct {
    co_master_config cfg;
    co_mstep steps[CO_MASTER_MAX_STEPS];
    uint8_t  n_steps;
    uint8_t  interp_value;          /* 0x60C2:01 */
    int8_t   interp_index;          /* 0x60C2:02 */
    uint8_t  started;               /* co_master_start was called */
    uint8_t  all_up;                /* every node reached OPERATIONAL once */
    uint64_t hb_next_us;            /* our next heartbeat */
    uint32_t sync_sent;             /* SYNCs sent */
    uint32_t sync_echoed;           /* SYNCs seen back on the bus (own_echo), else = sync_sent */
    uint32_t echo_missing;          /* echoes that will not come (co_master_sync_sent echo_lost) */
    co_master_node node[CO_MASTER_MAX_NODES];
    /* counters (only go up) */
    uint32_t hbs_sent, frames_in, other_master, stale, duplicate, late, bad;
    uint32_t sdo_unrelated;         /* SDO answers that did not fit the outstanding request (dropped) */
} co_master;

/* What a received frame was (co_master_on_frame). */
typedef enum {
    CO_MRX_NONE = 0,      /* ours and handled (heartbeat, SDO, statusword, EMCY), or our own echo */
    CO_MRX_POSITION,      /* a TPDO1 of node *k: pos[] for SYNC pos_sync */
    CO_MRX_STALE,         /* a TPDO1 whose SYNC is unknown (none sent yet, or an echo was lost) */
    CO_MRX_DUPLICATE,     /* a second TPDO1 of node *k for one SYNC: a second node with that id */
    CO_MRX_LATE,          /* another TPDO1 of node *k in one SYNC interval after intervals it left
                           * empty: the earlier ones were its late answers; pos[] holds the newest */
    CO_MRX_OTHER_MASTER,  /* SYNC, NMT, or an RPDO of one of our nodes, that we did not send */
    CO_MRX_BAD,           /* one of our nodes' identifiers with a length CANopen or our map does not allow */
    CO_MRX_FOREIGN        /* not ours: another node, or a kind we do not use */
} co_mrx;

/* The defaults listed in co_master_config. */
void co_master_config_default(co_master_config *cfg);

/* Initialise (phase IDLE for every node) and build the configuration step
 * list. Returns NULL, or a static string saying which configuration value it
 * refuses (node ids, axes, a SYNC period 0x60C2 cannot express as value *
 * 10^index s with value 1..255 and index -3..-6, too many steps). */
const char *co_master_init(co_master *m, const co_master_config *cfg);

/* Start every node: NMT reset communication, our boot-up message; heartbeats
 * from now on (PRE-OPERATIONAL until every node is started, then OPERATIONAL). */
void co_master_start(co_master *m, uint64_t now_us, co_txq *q);

/* 1 when every node is (or has been) OPERATIONAL, -1 when a node failed its
 * first start (*k its index, may be NULL), 0 while the start is under way. */
int co_master_started(const co_master *m, unsigned *k);

/* Feed one received frame; own = 1 for our own frame echoed by the driver.
 * Handles heartbeats, boot-up, SDO answers, EMCY, TPDO1 (positions) and TPDO2
 * (statuswords) of our nodes; *k (may be NULL) receives the node index where
 * the frame was a node's. */
co_mrx co_master_on_frame(co_master *m, const co_frame *f, int own, uint64_t now_us, co_txq *q, unsigned *k);

/* Timers and progress: our heartbeat, boot-up and SDO deadlines, the next
 * configuration request, heartbeat consumer timeouts, the controlwords of the
 * CiA 402 sequencer (RPDO2 on change, at least control_min_ms apart, and every
 * status_timer_ms). Call every tick. */
void co_master_poll(co_master *m, uint64_t now_us, co_txq *q);

/* The SYNC frame (DLC 0). */
void co_master_sync_frame(co_frame *out);
/* The SYNC frame went on the bus; echo_lost = 1 when its own echo will not
 * come (the driver dropped it). Not called for a SYNC that failed to send. */
void co_master_sync_sent(co_master *m, int echo_lost);

/* Queue the targets of node k for the next SYNC: RPDO1 (0x607A of each axis,
 * counts, absolute multi-turn) and, with cfg.velocity_offset, RPDO3 (0x60B1,
 * counts/s). Nothing for a node that is not OPERATIONAL. */
void co_master_targets(co_master *m, unsigned k, const int32_t pos[CO_MASTER_AXES], const int32_t vel[CO_MASTER_AXES],
                       co_txq *q);

/* The state axis a of node k should walk to (one legal transition per
 * statusword, co402_master_cw). */
void co_master_want(co_master *m, unsigned k, unsigned a, co402_want want);

/* The drive-side fault reset of node k: one fault-reset edge for each axis in
 * Fault; a node that left OPERATIONAL or failed is configured and started
 * again (a node that never booted: reset communication again); an EMCY
 * warning with no axis in Fault is acknowledged. */
void co_master_fault_reset(co_master *m, unsigned k, uint64_t now_us, co_txq *q);

/* An NMT command (CO_NMT_CS_*) to node k. */
void co_master_nmt(co_master *m, unsigned k, uint8_t cs, co_txq *q);

/* At exit: controlword Disable voltage to every axis (Switch on disabled), then
 * NMT enter PRE-OPERATIONAL, for every OPERATIONAL node. */
void co_master_shutdown(co_master *m, co_txq *q);

/* Events of node k since the last call (CO_ME_*), cleared. */
uint32_t co_master_take_events(co_master *m, unsigned k);

/* 1 if every axis of node k is Operation enabled (and the node OPERATIONAL). */
int co_master_enabled(const co_master *m, unsigned k);

/* Step i of the configuration list (for logs, tests), NULL past the end. */
const co_mstep *co_master_step_at(const co_master *m, unsigned i);

#ifdef __cplusplus
}
#endif
#endif /* CO_MASTER_H */
