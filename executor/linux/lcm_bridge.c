/* lcm_bridge.c -- see lcm_bridge.h. */
#define _GNU_SOURCE
#include "lcm_bridge.h"

#include <errno.h>
#include <lcm/lcm.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../canopen/co_names.h"
#include "control_msg.h"
#include "vsa_can_command_t.h"
#include "vsa_can_feedback_t.h"
#include "vsa_control_reply_t.h"
#include "vsa_exec_state_t.h"

int64_t rt_now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static int64_t utime_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    return (int64_t)t.tv_sec * 1000000LL + t.tv_nsec / 1000;
}

static void set_event(lcm_bridge *b, const char *msg)
{
    snprintf(b->event, sizeof b->event, "%.*s", (int)sizeof b->event - 1, msg);
    b->event_ns = rt_now_ns();
}

static void reply(lcm_bridge *b, int command, int accepted, const char *reason)
{
    vsa_control_reply_t r;
    r.utime = utime_now();
    r.name = (char *)b->name;
    r.run_id = b->run_id;
    r.command = (int8_t)command;
    r.accepted = accepted ? 1 : 0;
    r.reason = (char *)reason;
    vsa_control_reply_t_publish((lcm_t *)b->lcm, b->ch_reply, &r);
}

/* Count a rejection, make it the last event and reply with the reason (cut to RT_EVENT_MAX). */
static void reject(lcm_bridge *b, int command, const char *reason)
{
    char why[RT_EVENT_MAX];
    snprintf(why, sizeof why, "%.*s", (int)sizeof why - 1, reason);
    atomic_fetch_add(&b->rejected, 1);
    char ev[RT_EVENT_MAX + 32];
    snprintf(ev, sizeof ev, "control rejected: %s", why);
    set_event(b, ev);
    reply(b, command, 0, why);
}

/* One NAME.control message: control_msg_check() decides whether it is acceptable;
 * here a swap's table is loaded, the request goes to the loop and its verdict
 * (or the rejection) is the reply. Counts every rejection. */
static void on_control(const lcm_recv_buf_t *rbuf, const char *channel, void *user)
{
    (void)channel;
    lcm_bridge *b = user;
    control_msg msg;
    if (!control_msg_check(rbuf->data, rbuf->data_size, b->name, b->run_id, &msg)) {
        reject(b, msg.command, msg.reason);
        return;
    }
    int cmd = msg.command;
    rt_request rq = {++b->next_id, (int8_t)cmd, msg.value, -1};
    if (cmd == RT_CMD_SWAP_TABLE) {
        char err[RT_EVENT_MAX * 2];
        if ((rq.table_slot = ts_load(msg.table_path, err, sizeof err)) < 0) {
            atomic_fetch_add(&b->swaps_refused, 1);
            reject(b, cmd, err);
            return;
        }
    }
    if (!rt_req_ring_push(b->req, &rq)) {
        if (rq.table_slot >= 0) ts_release(rq.table_slot);
        reject(b, cmd, "busy: too many requests in flight");
        return;
    }
    /* wait for the loop's verdict (the loop answers within a few ticks) */
    int64_t deadline = rt_now_ns() + 3000000000LL;
    rt_result res;
    int got = 0;
    while (!got && rt_now_ns() < deadline) {
        while (rt_res_ring_pop(b->res, &res))
            if (res.id == rq.id) { got = 1; break; }
        if (!got) {
            struct timespec ts = {0, 1000000};
            nanosleep(&ts, NULL);
        }
    }
    if (!got) reject(b, cmd, "no answer from the loop");
    else reply(b, cmd, res.accepted, res.accepted ? "ok" : res.reason);
}

static void publish(lcm_bridge *b)
{
    int fresh;
    const rt_snapshot *s = rt_snap_buf_take(b->snap, &fresh);
    vsa_exec_state_t m;
    memset(&m, 0, sizeof m);
    m.utime = utime_now();
    m.run_id = b->run_id;
    m.name = (char *)b->name;
    m.mode = s->mode;
    m.stop_kind = s->stop_kind;
    m.tick = (int64_t)s->tick;
    m.rate_hz = s->rate_hz;
    m.phase = s->phase;
    m.cycle = (int64_t)s->cycle;
    m.period_s = s->period_s;
    m.period_target_s = s->period_target_s;
    memcpy(m.cmd_pos, s->cmd_pos, sizeof m.cmd_pos);
    memcpy(m.cmd_vel, s->cmd_vel, sizeof m.cmd_vel);
    memcpy(m.meas_pos, s->meas_pos, sizeof m.meas_pos);
    memcpy(m.track_err, s->track_err, sizeof m.track_err);
    memcpy(m.follow_window, s->follow_window, sizeof m.follow_window);
    m.max_abs_track_err = s->max_abs_track_err;
    m.overruns = (int64_t)s->overruns;
    m.slipped_ticks = (int64_t)s->slipped_ticks;
    m.max_late_us = s->max_late_us;
    m.fault_bits = s->fault_bits;
    memcpy(m.joint_state, s->joint_state, sizeof m.joint_state);
    memcpy(m.joint_faults, s->joint_faults, sizeof m.joint_faults);
    m.can_tx = (int64_t)s->can_tx;
    m.can_tx_fail = (int64_t)s->can_tx_fail;
    m.can_rx = (int64_t)s->can_rx;
    m.can_rx_stale = (int64_t)s->can_rx_stale;
    m.can_rx_bad = (int64_t)s->can_rx_bad;
    m.can_rx_foreign = (int64_t)s->can_rx_foreign;
    m.can_err_frames = (int64_t)s->can_err_frames;
    uint64_t brej = atomic_load(&b->rejected);
    m.ctrl_accepted = (int64_t)s->ctrl_accepted;
    m.ctrl_rejected = (int64_t)(s->ctrl_rejected + brej);
    /* the newer of the loop's and the bridge's last event */
    m.last_event = (char *)(b->event[0] && b->event_ns > s->last_event_ns ? b->event : s->last_event);
    m.table_crc = (int32_t)s->table_crc;
    m.table_swaps = (int64_t)s->table_swaps;
    m.table_swaps_refused = (int64_t)(s->table_swaps_refused + atomic_load(&b->swaps_refused));
    for (int j = 0; j < 3; ++j) {
        m.node_id[j] = s->node_id[j];
        m.nmt_state[j] = s->nmt_state[j];
        m.emcy_code[j] = s->emcy_code[j];
        m.emcy_register[j] = s->emcy_register[j];
        m.emcy_name[j] = (char *)co_emcy_name((uint16_t)s->emcy_code[j]);
    }
    memcpy(m.axis_state, s->axis_state, sizeof m.axis_state);
    memcpy(m.statusword, s->statusword, sizeof m.statusword);
    m.can_rx_other_master = (int64_t)s->can_rx_other_master;
    m.can_rx_duplicate = (int64_t)s->can_rx_duplicate;
    vsa_exec_state_t_publish((lcm_t *)b->lcm, b->ch_state, &m);

    vsa_can_command_t c;
    c.utime = m.utime;
    c.run_id = b->run_id;
    c.tick = (int64_t)s->cmd_tick;
    c.seq = (int8_t)s->seq;
    c.enable = (int8_t)s->req_bits;
    memcpy(c.pos, s->sent_pos, sizeof c.pos);
    memcpy(c.vel, s->sent_vel, sizeof c.vel);
    vsa_can_command_t_publish((lcm_t *)b->lcm, b->ch_cmd, &c);

    vsa_can_feedback_t f;
    f.utime = m.utime;
    f.run_id = b->run_id;
    for (int j = 0; j < 3; ++j) {
        f.rx_tick[j] = (int64_t)s->fb_tick[j];
        f.seq_echo[j] = (int8_t)s->fb_seq[j];
        f.state[j] = s->joint_state[j];
        f.faults[j] = s->joint_faults[j];
    }
    memcpy(f.pos, s->fb_pos, sizeof f.pos);
    vsa_can_feedback_t_publish((lcm_t *)b->lcm, b->ch_fb, &f);
    atomic_fetch_add(&b->published, 1);
}

static void *thread_main(void *arg)
{
    lcm_bridge *b = arg;
    int64_t period = (int64_t)(1e9 / b->state_rate);
    int64_t next = rt_now_ns();
    while (!atomic_load(&b->stop)) {
        int64_t now = rt_now_ns();
        if (now >= next) {
            publish(b);
            next += period;
            if (next < now) next = now + period;
        }
        int64_t wait_ms = (next - rt_now_ns()) / 1000000;
        if (wait_ms < 0) wait_ms = 0;
        if (wait_ms > 100) wait_ms = 100;
        if (lcm_handle_timeout((lcm_t *)b->lcm, (int)wait_ms) < 0) {
            struct timespec ts = {0, 10000000};
            nanosleep(&ts, NULL);
        }
    }
    publish(b);
    return NULL;
}

static void warn_ttl(const char *url)
{
    const char *t = strstr(url, "ttl=");
    if (t && atoi(t + 4) > 0)
        fprintf(stderr,
                "vsaexec: WARNING: LCM URL '%s' sets ttl=%d: state and control leave this host; LCM has no "
                "authentication, anyone on that network can read the state and send control messages "
                "(only the run_id check protects the executor)\n", url, atoi(t + 4));
}

int lcm_bridge_start(lcm_bridge *b, char *err, size_t errlen)
{
    if (strlen(b->name) >= RT_NAME_MAX) { snprintf(err, errlen, "--name too long"); return -1; }
    snprintf(b->ch_state, sizeof b->ch_state, "%s.state", b->name);
    snprintf(b->ch_cmd, sizeof b->ch_cmd, "%s.cmd", b->name);
    snprintf(b->ch_fb, sizeof b->ch_fb, "%s.fb", b->name);
    snprintf(b->ch_control, sizeof b->ch_control, "%s.control", b->name);
    snprintf(b->ch_reply, sizeof b->ch_reply, "%s.control_reply", b->name);
    warn_ttl(b->url);
    lcm_t *l = lcm_create(b->url);
    if (!l) { snprintf(err, errlen, "lcm_create(%s) failed (for udpm: is there a multicast route?)", b->url); return -1; }
    b->lcm = l;
    atomic_init(&b->stop, 0);
    atomic_init(&b->rejected, 0);
    atomic_init(&b->swaps_refused, 0);
    atomic_init(&b->published, 0);
    if (!lcm_subscribe(l, b->ch_control, on_control, b)) {
        snprintf(err, errlen, "lcm_subscribe(%s) failed", b->ch_control);
        lcm_destroy(l);
        return -1;
    }
    int rc = pthread_create(&b->thread, NULL, thread_main, b);
    if (rc) {
        snprintf(err, errlen, "pthread_create: %s", strerror(rc));
        lcm_destroy(l);
        return -1;
    }
    return 0;
}

void lcm_bridge_stop(lcm_bridge *b)
{
    if (!b->lcm) return;
    atomic_store(&b->stop, 1);
    pthread_join(b->thread, NULL);
    lcm_destroy((lcm_t *)b->lcm);
    b->lcm = NULL;
}
