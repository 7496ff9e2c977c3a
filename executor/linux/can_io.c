/* can_io.c -- vsaexec's side of the bus, the CANopen master; see can_io.h and
 * executor/protocol/PROTOCOL.md. */
#define _GNU_SOURCE
#include "can_io.h"

#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include <linux/can/error.h>

#include "../canopen/co_names.h"
#include "../core/vsa_units.h"
#include "frame_conv.h"

#define MAX_RX_PER_TICK 64

/* ------------------------------------------------------------------ units
 * The bus and the core both count 2^-20 turn (int32, absolute multi-turn,
 * modulo 2^32: executor/core/vsa_units.h); radians only for LCM and logs. */

void vx_can_io_meas_counts(const vx_can_io *io, int32_t meas[6])
{
    for (int c = 0; c < 6; ++c) meas[c] = io->meas_init[c] ? io->meas_counts[c] : 0;
}

/* A new position actual value: the first is the absolute position; each next
 * one moves the previous by the count difference modulo 2^32, so the measured
 * angle stays continuous across the counter's wrap. */
static void take_position(vx_can_io *io, unsigned c, int32_t counts)
{
    io->fb_pos[c] = vsa_pos_to_rad(counts);
    if (!io->meas_init[c]) {
        io->meas[c] = vsa_pos_to_rad(counts);
        io->meas_init[c] = 1;
    } else {
        io->meas[c] += (double)vsa_pos_diff(counts, io->meas_counts[c]) * VSA_RAD_PER_COUNT;
    }
    io->meas_counts[c] = counts;
}

void vx_can_io_bus_plan(const vx_options *o, co_bus_plan *p)
{
    co_bus_plan_default(p);
    p->nodes = 3;
    p->sync_hz = o->cmd_hz;
    p->velocity_offset = 1;
    if (co_bus_load(p, 1000000u, NULL) > 0.6) p->velocity_offset = 0;
}

const char *vx_can_io_config(const vx_options *o, co_master_config *cfg)
{
    co_master_config_default(cfg);
    cfg->n_nodes = 3;
    for (unsigned k = 0; k < 3; ++k) cfg->node_id[k] = (uint8_t)o->nodes[k];
    if (1000000u % o->cmd_hz) return "--cmd-rate must give a whole number of microseconds per command period";
    cfg->sync_us = 1000000u / o->cmd_hz;
    double to = o->drive_timeout_ms;
    cfg->rpdo_timeout_ms = (uint16_t)(to > 60000 ? 60000 : to);
    /* heartbeat consumer times: three heartbeat periods, or the drive timeout when that is longer */
    double hb_to = 3.0 * cfg->hb_ms > to ? 3.0 * cfg->hb_ms : to;
    cfg->hb_timeout_ms = (uint16_t)(hb_to > 60000 ? 60000 : hb_to);
    cfg->follow_window = (uint32_t)(o->follow_window * VSA_COUNTS_PER_RAD + 0.5);
    cfg->follow_timeout_ms = (uint16_t)o->follow_timeout_ms;
    /* quick stop: from the fastest channel's speed limit to rest in 0.1 s */
    double vmax = 0;
    for (int c = 0; c < 6; ++c) vmax = o->vmax[c] > vmax ? o->vmax[c] : vmax;
    double dec = vmax / 0.1 * VSA_COUNTS_PER_RAD;
    cfg->qs_decel = dec >= 4294967295.0 ? 0xFFFFFFFFu : (uint32_t)(dec + 0.5);
    cfg->boot_timeout_ms = (uint16_t)(o->boot_timeout_s * 1000.0 + 0.5);
    co_bus_plan plan;
    vx_can_io_bus_plan(o, &plan);
    cfg->velocity_offset = plan.velocity_offset;
    return NULL;
}

/* ------------------------------------------------------------------ open */
static int64_t mono_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static uint64_t now_us(const vx_can_io *io) { return (uint64_t)(mono_ns() - io->t0_ns) / 1000u; }

int vx_can_io_open(vx_can_io *io, const char *spec, const co_master_config *cfg, unsigned ticks_per_cmd,
                   vx_events *ev, char *err, size_t errlen)
{
    memset(io, 0, sizeof *io);
    io->ev = ev;
    io->ticks_per_cmd = ticks_per_cmd;
    const char *e = co_master_init(&io->m, cfg);
    if (e) {
        snprintf(err, errlen, "CANopen master: %s", e);
        return -1;
    }
    co_txq_init(&io->q);
    io->t0_ns = mono_ns();
    /* NMT and SYNC (another master's, and our own echo), EMCY, TPDO1/2, SDO answers,
     * heartbeats, and RPDO1 (another master's targets to our nodes) */
    vsa_can_filter filt[] = {{CO_ID_NMT, 0x7ff}, {0x080, 0x780}, {0x180, 0x780}, {0x280, 0x780},
                             {0x200, 0x780}, {0x580, 0x780}, {0x700, 0x780}};
    return vsa_can_open(&io->can, spec, filt, sizeof filt / sizeof filt[0], VSA_CAN_ERR_FRAMES | VSA_CAN_OWN_ECHO, err,
                        errlen) < 0 ? -1 : 0;
}

void vx_can_io_close(vx_can_io *io) { vsa_can_close(&io->can); }

/* The joint whose RPDO1 id this is, or -1. */
static int rpdo1_joint(const vx_can_io *io, uint32_t id)
{
    for (unsigned k = 0; k < io->m.cfg.n_nodes; ++k)
        if (id == CO_ID_RPDO(0, io->m.node[k].id)) return (int)k;
    return -1;
}

/* Joint k's targets from its RPDO1 p (one int32 position per axis) into chan; 0 when too short. */
static int rpdo1_targets(const vx_can_io *io, unsigned k, const co_frame *p, int32_t chan[6])
{
    if (p->dlc < 4u * io->m.cfg.axes) return 0;
    for (unsigned a = 0; a < io->m.cfg.axes; ++a) chan[k + 3u * a] = (int32_t)co_get_u32(&p->data[4u * a]);
    return 1;
}

/* A SYNC or RPDO1 the transport took waits for its echo; the oldest record is
 * overwritten when VX_SENT_TRACK are waiting (its joint then falls back to in_force). */
static void track_sent(vx_can_io *io, int k, const co_frame *p)
{
    if (p->id != CO_ID_SYNC && k < 0) return;
    if (io->sent_head - io->sent_tail == VX_SENT_TRACK) {
        int old = rpdo1_joint(io, io->sent[io->sent_tail % VX_SENT_TRACK].id);
        if (old >= 0 && io->rpdo1_seq[old] == io->sent_tail) io->on_bus_seen[old] = 0;
        io->sent_tail++;
    }
    unsigned i = io->sent_head % VX_SENT_TRACK;
    io->sent[i].id = p->id;
    io->sent[i].dlc = p->dlc;
    memcpy(io->sent[i].data, p->data, sizeof io->sent[i].data);
    if (k >= 0) io->rpdo1_seq[k] = io->sent_head;
    io->sent_head++;
}

/* Our own frame came off the bus: it and everything taken before it are
 * resolved, those passed over dropped. An echo of a frame not waiting (one
 * overwritten, or not tracked) changes nothing. Identical frames match the
 * oldest: the same target either way. */
static void on_echo(vx_can_io *io, const co_frame *p)
{
    for (uint32_t s = io->sent_tail; s != io->sent_head; ++s) {
        const unsigned i = s % VX_SENT_TRACK;
        if (io->sent[i].id != p->id || io->sent[i].dlc != p->dlc ||
            memcmp(io->sent[i].data, p->data, p->dlc) != 0)
            continue;
        io->tx_dropped += s - io->sent_tail;
        io->sent_tail = s + 1u;
        int k = rpdo1_joint(io, p->id);
        if (k >= 0 && rpdo1_targets(io, (unsigned)k, p, io->on_bus)) io->on_bus_seen[k] = 1;
        return;
    }
}

/* Joint k's last RPDO1 taken has been echoed or passed over (none taken: resolved). */
static int rpdo1_resolved(const vx_can_io *io, unsigned k)
{
    return !io->in_force_seen[k] || io->sent_head - io->rpdo1_seq[k] > io->sent_head - io->sent_tail;
}

static int can_send(vx_can_io *io, uint64_t tick, const co_frame *p)
{
    struct can_frame f;
    co_to_can(p, &f);
    int rc = vsa_can_send(&io->can, &f);
    if (rc == 0) {
        io->tx++;
        io->tx_fail_run = 0;
        /* the last target the transport took per drive, and the frame awaiting its echo */
        int k = rpdo1_joint(io, p->id);
        if (k >= 0 && rpdo1_targets(io, (unsigned)k, p, io->in_force)) io->in_force_seen[k] = 1;
        track_sent(io, k, p);
        return 0;
    }
    io->tx_fail++;
    if (io->tx_fail_run++ == 0) io->tx_fail_since = tick;
    io->tx_last_err = -rc;
    if (rc != -ENOBUFS && rc != -EAGAIN && io->tx_fail_run == 1) vx_event(io->ev, "CAN send failed: %s", strerror(-rc));
    return rc;
}

static void flush(vx_can_io *io, uint64_t tick)
{
    co_frame f;
    while (co_txq_pop(&io->q, &f)) (void)can_send(io, tick, &f);
}

/* ------------------------------------------------------------------ events */
static const char *state_name(uint8_t s) { return co402_state_name((co402_state)s); }

static void describe_failure(const co_master_node *d, char *buf, size_t n)
{
    const char *obj = co_object_name(d->fail_index);
    switch (d->fail) {
    case CO_MFAIL_NO_BOOT:
        snprintf(buf, n, "node %u sent no boot-up message within the boot timeout after NMT reset communication",
                 d->id);
        break;
    case CO_MFAIL_ABORT:
        snprintf(buf, n, "node %u refused the write of 0x%04X:%02X (%s) = 0x%X: SDO abort 0x%08X (%s)", d->id,
                 d->fail_index, d->fail_sub, obj, d->fail_expected, d->fail_code, co_abort_name(d->fail_code));
        break;
    case CO_MFAIL_TIMEOUT:
    case CO_MFAIL_PROTOCOL:
        snprintf(buf, n, "node %u: SDO transfer of 0x%04X:%02X (%s) failed: abort 0x%08X (%s)", d->id, d->fail_index,
                 d->fail_sub, obj, d->fail_code, co_abort_name(d->fail_code));
        break;
    case CO_MFAIL_READBACK:
        snprintf(buf, n, "node %u read back 0x%04X:%02X (%s) = 0x%X after writing 0x%X", d->id, d->fail_index,
                 d->fail_sub, obj, d->fail_value, d->fail_expected);
        break;
    case CO_MFAIL_CHECK:
        snprintf(buf, n, "node %u: 0x%04X:%02X (%s) = 0x%X is not what a CiA 402 drive in cyclic synchronous "
                 "position mode reports (0x%X)", d->id, d->fail_index, d->fail_sub, obj, d->fail_value,
                 d->fail_expected);
        break;
    case CO_MFAIL_NO_START:
        snprintf(buf, n, "node %u did not report OPERATIONAL after NMT start", d->id);
        break;
    case CO_MFAIL_DUPLICATE:
        snprintf(buf, n, "node %u answered SDO requests twice (%u answers too many): two devices with node id %u "
                 "on the bus", d->id, d->fail_value, d->id);
        break;
    default:
        snprintf(buf, n, "node %u failed", d->id);
        break;
    }
}

/* Events of the master, one line each (the first of each kind per node per call). */
static void report_nodes(vx_can_io *io)
{
    for (unsigned k = 0; k < io->m.cfg.n_nodes; ++k) {
        uint32_t e = co_master_take_events(&io->m, k);
        if (!e) continue;
        const co_master_node *d = &io->m.node[k];
        if (e & CO_ME_BOOT) vx_event(io->ev, "node %u (joint %u): boot-up", d->id, k + 1);
        if (e & CO_ME_STARTED) vx_event(io->ev, "node %u (joint %u): configured and OPERATIONAL", d->id, k + 1);
        if ((e & CO_ME_NMT) && !(e & CO_ME_BOOT))
            vx_event(io->ev, "node %u (joint %u): NMT state %s%s", d->id, k + 1, co_nmt_state_name(d->nmt),
                     (d->faults & CO_MF_NMT) ? ": left OPERATIONAL" : "");
        if (e & CO_ME_STATE)
            vx_event(io->ev, "node %u (joint %u): %s / %s (statusword 0x%04x 0x%04x)", d->id, k + 1,
                     state_name(d->state[0]), state_name(d->state[1]), d->statusword[0], d->statusword[1]);
        if (e & CO_ME_EMCY) {
            char reg[80];
            vx_event(io->ev, "node %u (joint %u): EMCY 0x%04X %s, error register 0x%02X %s, axis %u", d->id, k + 1,
                     d->emcy.code, co_emcy_name(d->emcy.code), d->emcy.reg, co_errreg_names(d->emcy.reg, reg, sizeof reg),
                     d->emcy.mfr[0] + 1u);
        }
        if (e & CO_ME_HB_LOST)
            vx_event(io->ev, "node %u (joint %u): heartbeat lost (none for %u ms)", d->id, k + 1, io->m.cfg.hb_timeout_ms);
        if (e & CO_ME_HB_BACK) vx_event(io->ev, "node %u (joint %u): heartbeat back", d->id, k + 1);
        if (e & CO_ME_FAILED) {
            char why[200];
            describe_failure(d, why, sizeof why);
            vx_event(io->ev, "node %u (joint %u): configuration failed: %s", d->id, k + 1, why);
        }
    }
}

/* Names the first error frame of each class (linux/can/error.h); all are counted. */
static void report_error_frame(vx_can_io *io, const struct can_frame *f)
{
    static const char *const cls[] = {"TX timeout", "lost arbitration", "controller problem", "protocol violation",
                                      "transceiver status", "no ACK", "bus-off", "bus error", "controller restarted"};
    uint32_t c = f->can_id & CAN_ERR_MASK, fresh = c & ~io->err_classes_seen;
    io->err_classes_seen |= c;
    for (unsigned b = 0; b < sizeof cls / sizeof cls[0]; ++b)
        if (fresh & (1u << b))
            vx_event(io->ev, "CAN error frame: %s (class 0x%03x, data %02x %02x %02x %02x); error frames so far %llu%s",
                     cls[b], 1u << b, f->data[0], f->data[1], f->data[2], f->data[3],
                     (unsigned long long)io->err_frames, (1u << b) == CAN_ERR_BUSOFF ? "" : ": counted, running on");
}

/* ------------------------------------------------------------------ receive */
static void on_frame(vx_can_io *io, uint64_t tick, const struct can_frame *cf, int own, vsa_exec_input *in, int *busoff)
{
    if (cf->can_id & CAN_ERR_FLAG) {
        io->err_frames++;
        report_error_frame(io, cf);
        if ((cf->can_id & CAN_ERR_BUSOFF) && busoff) *busoff = 1;
        return;
    }
    co_frame p;
    if (co_from_can(cf, &p)) {
        io->rx_foreign++;
        return;
    }
    unsigned k = 0;
    co_mrx r = co_master_on_frame(&io->m, &p, own, now_us(io), &io->q, &k);
    if (own) {
        on_echo(io, &p);
        return;
    }
    switch (r) {
    case CO_MRX_NONE:
        io->rx++;
        break;
    case CO_MRX_LATE:
        io->rx_stale++;              /* the interval's first TPDO1 answered the SYNC before */
        io->last_stale_tick = tick;
        __attribute__((fallthrough));   /* the second is this SYNC's */
    case CO_MRX_POSITION: {
        io->rx++;
        const co_master_node *d = &io->m.node[k];
        for (unsigned a = 0; a < 2; ++a) take_position(io, k + 3u * a, d->pos[a]);
        io->fb_sync[k] = d->pos_sync;
        io->fb_tick[k] = tick;
        io->have_fb[k] = 1;
        if (in && (!io->gate || co_master_enabled(&io->m, k))) in->fresh_mask |= (uint8_t)(1u << k);
        break;
    }
    case CO_MRX_STALE:
        io->rx_stale++;
        io->last_stale_tick = tick;
        break;
    case CO_MRX_DUPLICATE:
        /* a second answer to the same SYNC: two drives use one node id */
        if (io->rx_duplicate++ == 0)
            vx_event(io->ev, "node %u: two TPDO1 frames for SYNC %u (a duplicated node on the bus?)",
                     io->m.node[k].id, io->m.node[k].pos_sync);
        io->dup_now |= 1u;
        break;
    case CO_MRX_OTHER_MASTER:
        if (io->rx_other_master++ == 0)
            vx_event(io->ev, "another master sends on this bus (ID 0x%03x, DLC %u)", p.id, p.dlc);
        io->rx_foreign++;
        io->dup_now |= 2u;
        break;
    case CO_MRX_BAD:
        io->rx_bad++;
        break;
    default:
        io->rx_foreign++;
        break;
    }
}

static void drain(vx_can_io *io, uint64_t tick, vsa_exec_input *in, int *busoff)
{
    struct can_frame f;
    for (int n = 0; n < MAX_RX_PER_TICK; ++n) {
        int rc = vsa_can_recv(&io->can, &f);
        if (rc == 0) break;
        if (rc < 0) {
            io->rx_bad++;
            break;
        }
        on_frame(io, tick, &f, rc == 2, in, busoff);
    }
    co_master_poll(&io->m, now_us(io), &io->q);
    flush(io, tick);
    report_nodes(io);
}

void vx_can_io_receive(vx_can_io *io, uint64_t tick, vsa_exec_input *in, int *busoff) { drain(io, tick, in, busoff); }

int vx_can_io_bring_up(vx_can_io *io, int (*stop)(void), double *took_ms, char *err, size_t errlen)
{
    int64_t t0 = mono_ns();
    co_master_start(&io->m, now_us(io), &io->q);
    flush(io, 0);
    for (;;) {
        struct pollfd pfd = {io->can.fd, POLLIN, 0};
        (void)poll(&pfd, 1, 1);
        drain(io, 0, NULL, NULL);
        unsigned k = 0;
        int st = co_master_started(&io->m, &k);
        if (st == 1) {
            if (took_ms) *took_ms = (double)(mono_ns() - t0) * 1e-6;
            return 0;
        }
        if (st < 0) {
            describe_failure(&io->m.node[k], err, errlen);
            return -1;
        }
        if (stop && stop()) {
            snprintf(err, errlen, "interrupted while starting the drives");
            return -1;
        }
    }
}

/* ------------------------------------------------------------------ send */
void vx_can_io_send_sync(vx_can_io *io, uint64_t tick)
{
    co_frame s;
    co_master_sync_frame(&s);
    uint64_t lost = io->can.tx_echo_lost;
    if (can_send(io, tick, &s) == 0) co_master_sync_sent(&io->m, io->can.tx_echo_lost != lost);
}

void vx_can_io_send_targets(vx_can_io *io, uint64_t tick, const vsa_exec_output *o, int reset_faulted)
{
    uint8_t bits = 0;
    int hold = o->mode == VSA_MODE_HOLD, waiting = o->mode == VSA_MODE_WAIT_FEEDBACK;
    /* before a start the core sees a drive's feedback only once the drive is enabled,
     * so its ramp begins where the enabled drives stand */
    io->gate = (uint8_t)(waiting || o->mode == VSA_MODE_IDLE);
    int reset_now = reset_faulted && !io->reset_prev;
    io->reset_prev = reset_faulted;
    uint64_t now = now_us(io);
    for (unsigned k = 0; k < io->m.cfg.n_nodes; ++k) {
        const co_master_node *d = &io->m.node[k];
        if (reset_now && d->faults) co_master_fault_reset(&io->m, k, now, &io->q);
        int32_t pos[2], vel[2];
        int enabled[2];
        uint8_t r = reset_faulted && d->faults ? 2u : 0u;
        for (unsigned a = 0; a < 2; ++a) {
            unsigned c = k + 3u * a;
            enabled[a] = d->phase == CO_MN_OPERATIONAL && !(d->faults & CO_MF_NMT) &&
                         d->state[a] == CO402_OPERATION_ENABLED;
            co402_want w;
            if (hold && !reset_faulted) w = enabled[a] ? CO402_WANT_ENABLED : CO402_WANT_DISABLED;
            else w = (o->enable || waiting) ? CO402_WANT_ENABLED : CO402_WANT_DISABLED;
            co_master_want(&io->m, k, a, w);
            if (w == CO402_WANT_ENABLED && !r) r = 1u;
            if (!enabled[a] || io->bus_hold) io->follow[c] = 0;
            else if (o->enable && !hold) io->follow[c] = 1;
        }
        /* The core's commands never step further than its bound from one command
         * period to the next, and the target in force is the last command sent,
         * unless frames to this drive were lost: then sending the command would
         * hand it those periods of motion at once. It keeps its target instead,
         * and the loop freezes with CAN_BUS (lost_joints). */
        int keep = io->bus_hold;
        for (unsigned a = 0; a < 2 && io->in_force_seen[k]; ++a) {
            unsigned c = k + 3u * a;
            uint32_t step = vsa_abs32u(vsa_pos_diff(o->pos[c], io->in_force[c]));
            if (io->follow[c] && io->step_cmd[c] > 0 && step > (uint32_t)io->step_cmd[c]) {
                keep = 1;
                io->lost_joints |= (uint8_t)(1u << k);
                if (step > io->lost_step) io->lost_step = step;
            }
        }
        for (unsigned a = 0; a < 2; ++a) {
            unsigned c = k + 3u * a;
            if (io->follow[c] && !keep) {
                pos[a] = o->pos[c];
                vel[a] = o->vel[c];
                io->sent_pos[c] = vsa_pos_to_rad(o->pos[c]);
                io->sent_vel[c] = vsa_pos_to_rad(o->vel[c]);
            } else if (keep && enabled[a] && io->in_force_seen[k]) {
                /* its frames do not get through: the drive keeps the target it has */
                pos[a] = io->on_bus_seen[k] ? io->on_bus[c] : io->in_force[c];
                vel[a] = 0;
                io->sent_pos[c] = vsa_pos_to_rad(pos[a]);
                io->sent_vel[c] = 0;
            } else {
                pos[a] = io->meas_counts[c];
                vel[a] = 0;
                io->sent_pos[c] = io->meas[c];
                io->sent_vel[c] = 0;
            }
        }
        bits |= (uint8_t)(r << (2 * k));
        /* a drive kept at its target gets nothing while its last one may still go out */
        if (io->have_fb[k] && !(keep && !rpdo1_resolved(io, k))) co_master_targets(&io->m, k, pos, vel, &io->q);
    }
    flush(io, tick);
    for (unsigned kind = 0; kind < 2; ++kind)
        io->dup_hist[kind] = (uint16_t)((io->dup_hist[kind] << 1) | ((io->dup_now >> kind) & 1u));
    io->dup_now = 0;
    io->cmd_tick = tick;
    io->req_bits = bits;
}

void vx_can_io_send_disable(vx_can_io *io, uint64_t tick)
{
    co_master_shutdown(&io->m, &io->q);
    flush(io, tick);
}

/* ------------------------------------------------------------------ state */
unsigned vx_can_io_dup_periods(const vx_can_io *io)
{
    return (unsigned)__builtin_popcount((unsigned)(io->dup_hist[0] | io->dup_hist[1])) + (io->dup_now ? 1u : 0u);
}

const char *vx_can_io_dup_kind(const vx_can_io *io)
{
    unsigned kinds = (io->dup_hist[0] || (io->dup_now & 1u) ? 1u : 0u) | (io->dup_hist[1] || (io->dup_now & 2u) ? 2u : 0u);
    return kinds == 1 ? "a node answered twice per SYNC"
         : kinds == 2 ? "SYNC/NMT/RPDO frames of another master"
                      : "nodes answered twice and another master sent";
}

int vx_can_io_any_joint_faulted(const vx_can_io *io)
{
    for (unsigned j = 0; j < io->m.cfg.n_nodes; ++j)
        if (io->m.node[j].faults) return 1;
    return 0;
}

int vx_can_io_ready(const vx_can_io *io)
{
    for (unsigned j = 0; j < io->m.cfg.n_nodes; ++j)
        if (io->m.node[j].faults || !co_master_enabled(&io->m, j)) return 0;
    return 1;
}

int8_t vx_can_io_joint_summary(const vx_can_io *io, unsigned j)
{
    const co_master_node *d = &io->m.node[j];
    if (d->faults) return 3;
    if (d->phase != CO_MN_OPERATIONAL) return 0;
    return co_master_enabled(&io->m, j) ? 2 : 1;
}
