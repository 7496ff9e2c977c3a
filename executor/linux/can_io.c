/* can_io.c -- vsaexec's side of the bus; see can_io.h and executor/protocol/PROTOCOL.md. */
#include "can_io.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

#include <linux/can/error.h>

#include "../core/protocol.h"
#include "frame_conv.h"

#define MAX_RX_PER_TICK 64

static const char *const joint_state_name[] = {"BOOT", "DISABLED", "ENABLED", "FAULT"};

int vx_can_io_open(vx_can_io *io, const char *spec, unsigned ticks_per_cmd, vx_events *ev, char *err, size_t errlen)
{
    memset(io, 0, sizeof *io);
    io->ev = ev;
    io->ticks_per_cmd = ticks_per_cmd;
    vsa_can_filter filt[] = {{VSA_PROTO_ID_SYNC, 0x7ff}, {0x100, 0x7fc}, {0x180, 0x7fc}, {0x700, 0x7fc}};
    return vsa_can_open(&io->can, spec, filt, sizeof filt / sizeof filt[0], 1, err, errlen) < 0 ? -1 : 0;
}

void vx_can_io_close(vx_can_io *io) { vsa_can_close(&io->can); }

static void can_send(vx_can_io *io, uint64_t tick, const vsa_proto_frame *p)
{
    struct can_frame f;
    vsa_to_can(p, &f);
    int rc = vsa_can_send(&io->can, &f);
    if (rc == 0) {
        io->tx++;
        return;
    }
    io->tx_fail++;
    if (io->tx_fail_run++ == 0) io->tx_fail_since = tick;
    io->tx_last_err = -rc;
    if (rc != -ENOBUFS && rc != -EAGAIN && io->tx_fail_run == 1) vx_event(io->ev, "CAN send failed: %s", strerror(-rc));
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

static void on_feedback(vx_can_io *io, uint64_t tick, const vsa_proto_frame *p, vsa_exec_input *in)
{
    unsigned j = 0;
    vsa_proto_fb fb;
    if (vsa_proto_decode_fb(p, &j, &fb) != VSA_PROTO_OK) {
        io->rx_bad++;
        return;
    }
    io->rx++;
    if (io->have_fb[j] && fb.seq_echo == io->fb_seq[j] && io->fb_tick[j] + 2u * io->ticks_per_cmd > tick) {
        /* a second answer to the same SYNC: two controllers use joint j's ID */
        if (io->rx_duplicate++ == 0)
            vx_event(io->ev, "joint %u: two feedback frames for SYNC %u (a duplicated node on the bus?)", j + 1,
                     fb.seq_echo);
        io->dup_now |= 1u;
        return;
    }
    if (vsa_proto_seq_age(io->seq, fb.seq_echo) > VX_FRESH_MAX_AGE || !io->cmd_tick) {
        io->rx_stale++;
        io->last_stale_tick = tick;
        return;
    }
    for (int k = 0; k < 2; ++k) {
        unsigned c = j + 3u * (unsigned)k;
        io->fb_pos[c] = fb.pos[k];
        if (!io->meas_init[c]) {
            io->meas[c] = fb.pos[k];
            io->meas_init[c] = 1;
        } else {
            io->meas[c] = vsa_proto_unwrap_near(fb.pos[k], io->meas[c]);
        }
    }
    /* (with a duplicated node the two controllers' states alternate: not an event each time) */
    if (fb.state != io->joint_state[j] && io->have_fb[j] && !io->dup_hist[0] && !io->dup_hist[1] && !io->dup_now)
        vx_event(io->ev, "joint %u: %s -> %s (faults 0x%02x)", j + 1, joint_state_name[io->joint_state[j] & 3],
                 joint_state_name[fb.state & 3], fb.faults);
    io->joint_state[j] = fb.state;
    io->joint_faults[j] = fb.faults;
    io->fb_seq[j] = fb.seq_echo;
    io->fb_tick[j] = tick;
    io->have_fb[j] = 1;
    in->fresh_mask |= (uint8_t)(1u << j);
}

void vx_can_io_receive(vx_can_io *io, uint64_t tick, vsa_exec_input *in, int *busoff)
{
    struct can_frame f;
    for (int n = 0; n < MAX_RX_PER_TICK; ++n) {
        int rc = vsa_can_recv(&io->can, &f);
        if (rc == 0) break;
        if (rc < 0) {
            io->rx_bad++;
            break;
        }
        if (f.can_id & CAN_ERR_FLAG) {
            io->err_frames++;
            report_error_frame(io, &f);
            if (f.can_id & CAN_ERR_BUSOFF) *busoff = 1;
            continue;
        }
        vsa_proto_frame p;
        if (vsa_from_can(&f, &p)) {
            io->rx_foreign++;
            continue;
        }
        unsigned j = 0;
        switch (vsa_proto_classify(p.id, &j)) {
        case VSA_PROTO_KIND_FB: on_feedback(io, tick, &p, in); break;
        case VSA_PROTO_KIND_HB: {
            vsa_proto_hb hb;
            if (vsa_proto_decode_hb(&p, &j, &hb) != VSA_PROTO_OK) io->rx_bad++;
            else io->rx++;
            break;
        }
        case VSA_PROTO_KIND_SYNC:
        case VSA_PROTO_KIND_CMD:
            /* another node commands this bus: a duplicated executor */
            if (io->rx_foreign++ == 0)
                vx_event(io->ev, "another node sends SYNC/CMD frames (ID 0x%03x) on this bus", p.id);
            io->dup_now |= 2u;
            break;
        default: io->rx_foreign++; break;
        }
    }
}

void vx_can_io_send_commands(vx_can_io *io, uint64_t tick, const vsa_exec_output *o, int reset_faulted)
{
    uint8_t bits = 0;
    /* No CMD frames before every joint has reported: there is nothing sensible to command yet. */
    int have_all = io->have_fb[0] && io->have_fb[1] && io->have_fb[2];
    for (unsigned j = 0; j < 3; ++j) {
        vsa_proto_cmd c = {{o->pos[j], o->pos[j + 3]}, {o->vel[j], o->vel[j + 3]}};
        vsa_proto_frame p;
        vsa_proto_encode_cmd(j, &c, &p);
        if (have_all) can_send(io, tick, &p);
        uint8_t r;
        if (reset_faulted && io->joint_state[j] == VSA_PROTO_JS_FAULT) r = VSA_PROTO_REQ_RESET;
        else r = o->enable ? VSA_PROTO_REQ_ENABLE : VSA_PROTO_REQ_DISABLE;
        bits |= (uint8_t)(r << (2 * j));
    }
    vsa_proto_sync y = {(uint8_t)(io->seq + 1),
                        {(uint8_t)(bits & 3), (uint8_t)((bits >> 2) & 3), (uint8_t)((bits >> 4) & 3)}};
    vsa_proto_frame p;
    vsa_proto_encode_sync(&y, &p);
    uint64_t fails = io->tx_fail;
    can_send(io, tick, &p);
    io->seq = y.seq;
    if (io->tx_fail == fails && io->tx_fail_run) io->tx_fail_run = 0;
    for (unsigned k = 0; k < 2; ++k)
        io->dup_hist[k] = (uint16_t)((io->dup_hist[k] << 1) | ((io->dup_now >> k) & 1u));
    io->dup_now = 0;
    io->cmd_tick = tick;
    io->req_bits = bits;
    memcpy(io->sent_pos, o->pos, sizeof io->sent_pos);
    memcpy(io->sent_vel, o->vel, sizeof io->sent_vel);
}

void vx_can_io_send_disable(vx_can_io *io, uint64_t tick)
{
    vsa_proto_sync y = {(uint8_t)(io->seq + 1), {VSA_PROTO_REQ_DISABLE, VSA_PROTO_REQ_DISABLE, VSA_PROTO_REQ_DISABLE}};
    vsa_proto_frame p;
    vsa_proto_encode_sync(&y, &p);
    can_send(io, tick, &p);
    io->seq = y.seq;
}

unsigned vx_can_io_dup_periods(const vx_can_io *io)
{
    return (unsigned)__builtin_popcount((unsigned)(io->dup_hist[0] | io->dup_hist[1])) + (io->dup_now ? 1u : 0u);
}

const char *vx_can_io_dup_kind(const vx_can_io *io)
{
    unsigned kinds = (io->dup_hist[0] || (io->dup_now & 1u) ? 1u : 0u) | (io->dup_hist[1] || (io->dup_now & 2u) ? 2u : 0u);
    return kinds == 1 ? "a joint answered twice per SYNC"
         : kinds == 2 ? "SYNC/CMD frames of another executor"
                      : "joints answered twice and another executor sent";
}

int vx_can_io_any_joint_faulted(const vx_can_io *io)
{
    for (unsigned j = 0; j < 3; ++j)
        if (io->joint_state[j] == VSA_PROTO_JS_FAULT) return 1;
    return 0;
}
