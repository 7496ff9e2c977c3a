/*
 * can_io.h -- vsaexec's side of the bus: the CANopen master of the three joint
 * drives (executor/canopen/co_master.h, executor/protocol/PROTOCOL.md) on a CAN
 * transport, and the watch on the bus itself: send failures (a full TX queue),
 * error frames and bus-off, a duplicated node (a drive answering twice per SYNC,
 * or SYNC/NMT/RPDO frames of another master).
 *
 * The API the loop calls, in this order (executor/linux/loop.c):
 *
 *   before the loop   vx_can_io_open, then vx_can_io_bring_up: every node booted,
 *                     configured by SDO with every value read back, started;
 *   every tick        vx_can_io_send_sync first thing after waking, in the
 *                     calls that end a command period (vx_can_io_period_ends);
 *                     vx_can_io_receive (drain, decode, the master's timers);
 *                     the core's step;
 *                     vx_can_io_send_targets in the ticks that end a command
 *                     period: RPDO1 for the next SYNC;
 *   at exit           vx_can_io_send_disable, vx_can_io_close.
 *
 * Timing: the targets sent after SYNC n take effect at SYNC n + 1 (CSP), one
 * command period of latency whatever the order of frames on the wire. A TPDO1
 * belongs to the last SYNC on the bus before it: the transport echoes our own
 * SYNC into the receive stream in bus order (VSA_CAN_OWN_ECHO), so the SYNC
 * number of each joint's feedback (fb_sync) is exact whenever the loop reads;
 * a drive must send its TPDO1 within the command period it belongs to.
 *
 * Units: the bus and the core carry int32 counts of 2^-20 turn (absolute,
 * multi-turn, modulo 2^32; executor/core/vsa_units.h): a position actual value
 * goes to the core as it came, a target leaves as the core computed it.
 *
 * One thread (the loop) owns a vx_can_io. No allocation after vx_can_io_open,
 * no blocking calls in the loop (the transport is non-blocking).
 */
#ifndef VSAEXEC_CAN_IO_H
#define VSAEXEC_CAN_IO_H

#include <stdint.h>

#include "../canopen/co_busload.h"
#include "../canopen/co_master.h"
#include "../core/vsa_exec.h"
#include "can_transport.h"
#include "events.h"
#include "options.h"

/* Own SYNC and RPDO1 frames awaiting their echo (a power of two): four a
 * command period, so 16 periods; a CAN controller's queue holds 10 frames by
 * default (txqueuelen). */
#define VX_SENT_TRACK 64u

typedef struct {
    vsa_can can;
    vx_events *ev;               /* where events go */
    unsigned ticks_per_cmd;      /* loop ticks per command period */
    co_master m;                 /* node k drives joint k (channels k and k + 3) */
    co_txq q;                    /* frames the master queued, sent at once */
    int64_t t0_ns;               /* CLOCK_MONOTONIC origin of the master's microseconds */
    /* feedback, in the core's units */
    double meas[6];              /* measured positions, rad, absolute multi-turn */
    int meas_init[6];
    int32_t meas_counts[6];      /* the last position actual values, counts */
    double fb_pos[6];            /* the last positions as received, rad (counts x 2 pi / 2^20) */
    uint32_t fb_sync[3];         /* the SYNC number each joint's feedback belongs to */
    int have_fb[3];
    uint64_t fb_tick[3];
    uint64_t last_stale_tick;
    uint8_t gate;                /* core in IDLE/WAIT_FEEDBACK: feedback counts as fresh only from enabled drives */
    uint8_t follow[6];           /* the axis is Operation enabled and takes the core's command (else: where it is) */
    /* The last RPDO1 to each drive that the transport took (a send that failed
     * never reaches it): the reference of the step rule below, and what a drive
     * is held at while the bus fails (bus_hold, set by the loop with CAN_BUS
     * latched) when no echo of its targets is known (on_bus below): so that
     * frames going out again after an outage do not step it to where the core's
     * set-point went meanwhile (executor/linux/README.md "The bus fails"). */
    int32_t in_force[6];         /* counts, per channel */
    uint8_t in_force_seen[3];    /* per joint: a target was taken since the start */
    uint8_t bus_hold;
    /* What reached the bus: a controller that echoes a frame once it is sent
     * (IFF_ECHO; vcan with echo=1) may still drop frames the transport took,
     * e.g. its queue at bus-off. Own SYNC and RPDO1 frames the transport took
     * wait in sent[] (oldest first, sequence numbers sent_tail..sent_head) for
     * their echo; an echo resolves every frame before it, a frame passed over
     * was dropped (tx_dropped). on_bus is the last RPDO1 per drive whose echo
     * came: the target the drive has. While the bus fails an enabled drive is
     * sent on_bus once its last RPDO1 is resolved, nothing before (it may still
     * go out: then that is its target), and in_force only when no echo of it was
     * ever seen or its record was overwritten (an echo that never comes). */
    struct { uint32_t id; uint8_t dlc, data[8]; } sent[VX_SENT_TRACK];
    uint32_t sent_head, sent_tail;
    uint32_t rpdo1_seq[3];       /* per joint: sequence number of its last RPDO1 taken */
    int32_t on_bus[6];           /* counts, per channel */
    uint8_t on_bus_seen[3];
    uint64_t tx_dropped;
    /* The core's step bound per command period, counts (its step_max times the
     * ticks of a period; 0: not checked), and the joints whose next command was
     * further than that from the target they have (lost frames), kept at their
     * target instead: the loop reads and clears lost_joints and lost_step. */
    int32_t step_cmd[6];
    uint8_t lost_joints;
    uint32_t lost_step;
    int reset_prev;              /* the RESUME's fault reset was asked for in the last command period */
    /* bus */
    uint64_t cmd_tick;           /* tick of the last targets sent (0: none yet) */
    uint8_t req_bits;            /* the last period's requests, 2 bits per joint: 0 disable, 1 enable, 2 fault reset */
    double sent_pos[6], sent_vel[6]; /* the last targets, rad (after quantisation to counts) */
    uint32_t tx_fail_run;        /* consecutive failed sends */
    uint64_t tx_fail_since;      /* tick of the first failure of the current run */
    int tx_last_err;
    /* A duplicated node, per kind (0: a drive answered twice per SYNC, 1: frames of
     * another master): bit k of dup_hist seen k command periods ago, dup_now bit kind in the current one */
    uint16_t dup_hist[2];
    unsigned dup_now;
    uint32_t err_classes_seen;   /* CAN error classes already reported */
    /* counters (only go up) */
    uint64_t tx, tx_fail, rx, rx_stale, rx_bad, rx_foreign, err_frames, rx_duplicate, rx_other_master;
} vx_can_io;

/* The PDO plan of the options (PROTOCOL.md "PDO plan"): three two-axis drives
 * at --cmd-rate; the velocity offset (RPDO3) every SYNC where the worst-case
 * load stays within 60 % of 1 Mbit/s with it, else off. */
void vx_can_io_bus_plan(const vx_options *o, co_bus_plan *p);

/* The master's configuration from the options (node ids, command period,
 * heartbeat and drive timeouts, following error window, quick stop
 * deceleration from --vmax, velocity offset where the bus load allows).
 * Returns NULL or a message naming what cannot be sent. */
const char *vx_can_io_config(const vx_options *o, co_master_config *cfg);

/* Open the transport named by spec with the master's receive filters and the
 * own echo, and initialise the master. Returns 0, or -1 with a message in err. */
int vx_can_io_open(vx_can_io *io, const char *spec, const co_master_config *cfg, unsigned ticks_per_cmd,
                   vx_events *ev, char *err, size_t errlen);
void vx_can_io_close(vx_can_io *io);

/* Boot, configure and start every node (co_master.h "Start sequence"), waiting
 * on the bus in 1 ms steps; stop() (may be NULL) interrupts. Returns 0 (every
 * node OPERATIONAL; *took_ms the time it took), or -1 with a message naming the
 * node, the object, the value and the abort code in err. */
int vx_can_io_bring_up(vx_can_io *io, int (*stop)(void), double *took_ms, char *err, size_t errlen);

/* 1 if the call about to step `elapsed` (>= 1) ticks from the loop's tick count
 * ends a command period (crosses a multiple of ticks_per_cmd): its SYNC goes first. */
static inline int vx_can_io_period_ends(const vx_can_io *io, uint64_t tick, uint32_t elapsed)
{
    return tick % io->ticks_per_cmd + elapsed >= io->ticks_per_cmd;
}

/* SYNC n, first thing after waking (the drives sample their positions at it). */
void vx_can_io_send_sync(vx_can_io *io, uint64_t tick);

/* Drain up to a bounded number of received frames at loop tick `tick`, then run
 * the master's timers: updates the feedback, sets in->fresh_mask for joints
 * with new positions (in IDLE and WAIT_FEEDBACK only from enabled drives, so a
 * START ramps from where the enabled drives stand), *busoff when
 * a bus-off error frame arrived. */
void vx_can_io_receive(vx_can_io *io, uint64_t tick, vsa_exec_input *in, int *busoff);

/* The targets for the next SYNC (RPDO1 per node), and what each axis should
 * be: enabled while the core is active or waiting for feedback; while it holds,
 * an axis stays as it is, unless a FAULT_RESET is pending (reset_faulted): then
 * faulted drives get their fault reset (once per FAULT_RESET) and every axis is
 * enabled, holding where it is. An axis that is not Operation enabled, or was
 * enabled during a HOLD, gets its own position as target (no jump). */
void vx_can_io_send_targets(vx_can_io *io, uint64_t tick, const vsa_exec_output *out, int reset_faulted);

/* At exit: controlword Disable voltage to every axis, NMT PRE-OPERATIONAL. */
void vx_can_io_send_disable(vx_can_io *io, uint64_t tick);

/* Command periods with a duplicated node among the last 16 (and the current one). */
unsigned vx_can_io_dup_periods(const vx_can_io *io);
/* A description of what the duplicate detection saw, for the event log. */
const char *vx_can_io_dup_kind(const vx_can_io *io);

/* The master's active fault causes for joint j's drive (CO_MF_*), 0 if none. */
static inline uint32_t vx_can_io_node_faults(const vx_can_io *io, unsigned j) { return io->m.node[j].faults; }
/* 1 if both axes of joint j's drive are Operation enabled. */
static inline int vx_can_io_joint_enabled(const vx_can_io *io, unsigned j) { return co_master_enabled(&io->m, j); }
/* 1 if some drive has an active fault. */
int vx_can_io_any_joint_faulted(const vx_can_io *io);
/* 1 if every drive is fault-free and enabled: a RESUME can ramp at once. */
int vx_can_io_ready(const vx_can_io *io);
/* The old protocol's joint state (0 BOOT, 1 DISABLED, 2 ENABLED, 3 FAULT) of
 * joint j, for the LCM fields that keep it (lcmtypes/exec_state_t.lcm). */
int8_t vx_can_io_joint_summary(const vx_can_io *io, unsigned j);

/* The measured positions as the core takes them (position actual values,
 * counts); 0 for a channel not yet reported. */
void vx_can_io_meas_counts(const vx_can_io *io, int32_t meas[6]);

/* Received frames that were malformed, including the transport's own count. */
static inline uint64_t vx_can_io_rx_bad(const vx_can_io *io) { return io->rx_bad + io->can.rx_bad; }

#endif
