/*
 * can_io.h -- vsaexec's side of the bus (executor/protocol/PROTOCOL.md): opens
 * the transport, drains and decodes the joints' frames each tick, sends the
 * command period's frames, and watches the bus itself: send failures (a full TX
 * queue), error frames and bus-off, and a duplicated node (a joint answering
 * twice per SYNC, or SYNC/CMD frames of another executor).
 *
 * One thread (the loop) owns a vx_can_io. No allocation after vx_can_io_open,
 * no blocking calls (the transport is non-blocking).
 */
#ifndef VSAEXEC_CAN_IO_H
#define VSAEXEC_CAN_IO_H

#include <stdint.h>

#include "../core/vsa_exec.h"
#include "can_transport.h"
#include "events.h"

/* Feedback is fresh while SYNC seq - seq_echo (mod 256) is at most this many command periods. */
#define VX_FRESH_MAX_AGE 2u

typedef struct {
    vsa_can can;
    vx_events *ev;               /* where events go */
    unsigned ticks_per_cmd;      /* loop ticks per command period */
    /* feedback */
    double meas[6];              /* unwrapped measured positions, rad */
    int meas_init[6];
    uint8_t joint_state[3], joint_faults[3], fb_seq[3];
    int have_fb[3];
    uint64_t fb_tick[3];
    double fb_pos[6];            /* as received (wrapped) */
    uint64_t last_stale_tick;
    /* bus */
    uint8_t seq;                 /* the last SYNC's sequence number */
    uint64_t cmd_tick;           /* tick of the last command period sent (0: none yet) */
    uint8_t req_bits;            /* the last SYNC's requests, 2 bits per joint */
    double sent_pos[6], sent_vel[6];
    uint32_t tx_fail_run;        /* consecutive failed sends */
    uint64_t tx_fail_since;      /* tick of the first failure of the current run */
    int tx_last_err;
    /* A duplicated node, per kind (0: a joint answered twice, 1: SYNC/CMD of another
     * node): bit k of dup_hist seen k command periods ago, dup_now bit kind in the current one */
    uint16_t dup_hist[2];
    unsigned dup_now;
    uint32_t err_classes_seen;   /* CAN error classes already reported */
    /* counters (only go up) */
    uint64_t tx, tx_fail, rx, rx_stale, rx_bad, rx_foreign, err_frames, rx_duplicate;
} vx_can_io;

/* Open the transport named by spec with the protocol's receive filters.
 * Returns 0, or -1 with a message in err. */
int vx_can_io_open(vx_can_io *io, const char *spec, unsigned ticks_per_cmd, vx_events *ev, char *err, size_t errlen);
void vx_can_io_close(vx_can_io *io);

/* Drain up to a bounded number of received frames at loop tick `tick`: updates
 * the feedback, sets in->fresh_mask for joints with fresh feedback, *busoff when
 * a bus-off error frame arrived. */
void vx_can_io_receive(vx_can_io *io, uint64_t tick, vsa_exec_input *in, int *busoff);

/* Send one command period for the core's output: 3 CMD (once every joint has
 * reported) and SYNC with per-joint requests (reset_faulted: RESET joints in FAULT). */
void vx_can_io_send_commands(vx_can_io *io, uint64_t tick, const vsa_exec_output *out, int reset_faulted);

/* Send a SYNC that disables every joint (at exit). */
void vx_can_io_send_disable(vx_can_io *io, uint64_t tick);

/* Command periods with a duplicated node among the last 16 (and the current one). */
unsigned vx_can_io_dup_periods(const vx_can_io *io);
/* A description of what the duplicate detection saw, for the event log. */
const char *vx_can_io_dup_kind(const vx_can_io *io);

/* 1 if some joint reports FAULT. */
int vx_can_io_any_joint_faulted(const vx_can_io *io);

/* Received frames that were malformed, including the transport's own count. */
static inline uint64_t vx_can_io_rx_bad(const vx_can_io *io) { return io->rx_bad + io->can.rx_bad; }

#endif
