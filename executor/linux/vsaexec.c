/*
 * vsaexec -- the Linux runtime of the executor (spec SYSTEM.md "Executor", "CAN",
 * "LCM"; issue 6). Plays a lookup table over CAN to the three joint controllers.
 *
 *   main thread (SCHED_FIFO when permitted): fixed-step loop on CLOCK_MONOTONIC
 *     with clock_nanosleep(TIMER_ABSTIME); per tick: drain CAN, take at most one
 *     control request, vsa_exec_step() (executor/core), every cmd_div ticks send
 *     3 CMD + SYNC, publish a snapshot into a triple buffer. No allocation, no
 *     locks, no blocking calls but the sleep and non-blocking socket I/O.
 *   LCM thread (lcm_bridge.c): publishes state, takes control messages.
 *   log thread: prints the loop's events to stderr.
 *
 * Overrun policy (README.md "Timing"): a tick whose wake-up is later than one
 * whole tick period counts every missed tick as an overrun; the core is stepped
 * once for each missed tick (so phase and cycle count stay locked to the
 * absolute clock, no drift) and the CAN I/O happens once with the newest
 * command. More than 1000 missed ticks (the process was stopped) re-base the
 * schedule on the current time instead, counted the same way.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/random.h>
#include <time.h>
#include <unistd.h>

#include <linux/can/error.h>

#include "../core/protocol.h"
#include "../core/vsa_exec.h"
#include "../core/vsa_interp.h"
#include "can_transport.h"
#include "frame_conv.h"
#include "lcm_bridge.h"
#include "runtime.h"

#define EXIT_OK 0
#define EXIT_RUNTIME 1
#define EXIT_USAGE 2
#define EXIT_TABLE 3
#define EXIT_START 4
#define EXIT_FAULT 5

#define MAX_RX_PER_TICK 64
#define HIST_US 20000
#define FRESH_MAX_AGE 2u          /* command periods */
#define ENABLE_TIMEOUT_PERIODS 25u
#define RESUME_TIMEOUT_PERIODS 100u
/* Sends failing this many command periods in a row (ENOBUFS: the TX queue is
 * full because the bus does not take frames) hold the arm: well before the
 * watchdog (50 ticks = 25 periods by default), so the cause is named. */
#define TX_FAIL_HOLD_PERIODS 10u
/* Feedback answered twice for one SYNC (two nodes use one joint's ID), or SYNC/CMD
 * frames of another node (a second executor), in this many of the last 16 command
 * periods means a duplicated node. One alone is not enough: CAN itself can
 * deliver a frame twice (an error in the last EOF bit makes the sender retransmit
 * a frame receivers already accepted). */
#define DUP_HOLD_PERIODS 3u

/* ---------------------------------------------------------------- options */
typedef struct {
    const char *table, *can, *lcm_url, *name;
    unsigned rate_hz, cmd_hz;
    double period_s, state_rate, vmax[6], watchdog_ms, tracking_limit, meas_margin, duration_s;
    long cycles;
    int wait_start, rt, prio, bus_load_only, quiet;
} options;

static void usage(FILE *o)
{
    fprintf(o,
"usage: vsaexec --table FILE --can SPEC [options]\n"
"Plays a lookup table (executor/TABLE_FORMAT.md) over CAN to the three joint\n"
"controllers (executor/protocol/PROTOCOL.md), monitored and controlled over LCM.\n"
"  --table FILE        the table to run (validated first; nothing runs if it is bad)\n"
"  --can SPEC          SocketCAN interface (can0, vcan0) or user-space loopback loop:NAME\n"
"  --rate HZ           loop rate (default 1000)\n"
"  --cmd-rate HZ       CAN command/feedback rate, divides --rate (default 500)\n"
"  --period S          cycle period in seconds (default 2)\n"
"  --vmax V[,V..]      actuator speed limits, rad/s, one or six values (default 10)\n"
"  --watchdog-ms MS    feedback age that leads to a hold (default 50)\n"
"  --tracking-limit E  hold when |measured - commanded| > E rad (default 0 = off)\n"
"  --meas-margin E     hold when a joint reports a position more than E rad beyond\n"
"                      the table's limits (default 0.05; winding channels exempt)\n"
"  --lcm URL           LCM URL (default udpm://239.255.76.67:7667?ttl=0; 'none': no LCM)\n"
"  --name NAME         executor name and LCM channel prefix (default vsa0)\n"
"  --state-rate HZ     LCM state publishing rate (default 50)\n"
"  --wait-start        do not start on launch; wait for an LCM start command\n"
"  --cycles N          bounded run: stop at the boundary after N cycles, then exit\n"
"  --duration S        bounded run: exit after S seconds\n"
"  --no-rt             do not ask for SCHED_FIFO and mlockall\n"
"  --prio N            SCHED_FIFO priority (default 80)\n"
"  --bus-load          print the protocol's worst-case bus load and exit\n"
"  --quiet             no event messages on stderr\n"
"examples:\n"
"  vsaexec --table table.bin --can vcan0 --period 1.5\n"
"  vsaexec --table table.bin --can loop:bus0 --lcm none --cycles 3\n"
"  vsaexec --table t.bin --can vcan0 --name left --lcm 'udpm://239.255.76.67:7667?ttl=0'\n"
"On exit prints one line 'vsaexec: summary key=value ...' on stdout (README.md).\n"
"exit status: 0 ok; 1 runtime error (CAN/LCM); 2 usage; 3 table refused;\n"
"             4 start refused (period too short, position outside limits); 5 ended in HOLD/fault\n");
}

static int parse_d(const char *s, double *v)
{
    char *e;
    errno = 0;
    double x = strtod(s, &e);
    if (errno || e == s || *e || !(x == x)) return -1;
    *v = x;
    return 0;
}

static int parse_u(const char *s, unsigned *v)
{
    char *e;
    errno = 0;
    unsigned long x = strtoul(s, &e, 10);
    if (errno || e == s || *e || x == 0 || x > 1000000) return -1;
    *v = (unsigned)x;
    return 0;
}

/* ---------------------------------------------------------------- state */
static volatile sig_atomic_t g_signals;
/* Set while the loop runs; exported (-rdynamic) so the test's LD_PRELOAD
 * allocation counter (tests/runtime/alloc_count.c) can tell loop from setup. */
volatile int vsa_rt_in_loop;
static void on_signal(int s) { (void)s; g_signals++; }

typedef struct {
    char msg[RT_EVENT_MAX];
} rt_event;
RT_RING(rt_event_ring, rt_event, 64)

static struct {
    options o;
    vsa_can can;
    vsa_exec ex;
    vsa_exec_config cfg;
    vsa_exec_output out;
    int active_slot;
    int64_t run_id;
    /* feedback */
    double meas[6];
    int meas_init[6];
    uint8_t joint_state[3], joint_faults[3], fb_seq[3];
    int have_fb[3];
    uint64_t fb_tick[3];
    double fb_pos[6];
    uint32_t not_enabled[3];
    /* bus */
    uint8_t seq;
    uint64_t cmd_tick;
    uint8_t req_bits;
    double sent_pos[6], sent_vel[6];
    uint32_t tx_fail_run;
    uint64_t tx_fail_since;     /* tick of the first failure of the current run */
    int tx_last_err;
    /* A duplicated node, per kind (0: a joint answered twice, 1: SYNC/CMD of another
     * node): bit k of dup_hist seen k command periods ago, dup_now bit kind in the current one */
    uint16_t dup_hist[2];
    unsigned dup_now;
    uint32_t err_classes_seen;  /* CAN error classes already reported */
    /* counters */
    uint64_t tick, overruns, can_tx, can_tx_fail, can_rx, can_rx_stale, can_rx_bad, can_rx_foreign,
        can_err_frames, can_rx_duplicate, ctrl_accepted, ctrl_rejected, swaps, swaps_refused, rebases;
    uint32_t rt_faults;
    int operator_hold;          /* the core's HOLD_REQUEST came from a control HOLD (not the runtime) */
    uint64_t last_stale_tick;
    double max_abs_track_err;
    int run_started;
    /* timing */
    uint32_t late_hist[HIST_US + 1], perr_hist[HIST_US + 1];
    uint64_t late_n, perr_n;
    int64_t late_max_ns, perr_max_ns;
    /* control */
    rt_snap_buf snap;
    rt_req_ring req;
    rt_res_ring res;
    rt_event_ring events;
    uint64_t events_lost;
    atomic_int log_stop;
    int resume_pending;
    rt_request resume_req;
    uint32_t resume_wait;
    char last_event[RT_EVENT_MAX];
    int64_t last_event_ns;
} G;

static void event(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void event(const char *fmt, ...)
{
    rt_event e;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e.msg, sizeof e.msg, fmt, ap);
    va_end(ap);
    memcpy(G.last_event, e.msg, sizeof G.last_event);
    G.last_event_ns = rt_now_ns();
    if (!rt_event_ring_push(&G.events, &e)) G.events_lost++;
}

static void *log_thread(void *arg)
{
    (void)arg;
    rt_event e;
    for (;;) {
        int stop = atomic_load(&G.log_stop);
        while (rt_event_ring_pop(&G.events, &e))
            if (!G.o.quiet) fprintf(stderr, "vsaexec: %s\n", e.msg);
        if (stop) break;
        struct timespec ts = {0, 5000000};
        nanosleep(&ts, NULL);
    }
    return NULL;
}

static int8_t pub_mode(uint8_t core_mode)
{
    switch (core_mode) {
    case VSA_MODE_IDLE: return RT_MODE_READY;
    case VSA_MODE_WAIT_FEEDBACK: return RT_MODE_WAIT_FEEDBACK;
    case VSA_MODE_RAMP: return RT_MODE_RAMP_IN;
    case VSA_MODE_RUN: return RT_MODE_RUN;
    case VSA_MODE_STOPPING: return RT_MODE_STOPPING;
    case VSA_MODE_STOPPED: return RT_MODE_STOPPED;
    case VSA_MODE_HOLD: return RT_MODE_HOLD;
    default: return RT_MODE_FAULT;
    }
}

static int32_t pub_faults(uint32_t core)
{
    int32_t f = (int32_t)G.rt_faults;
    if (core & VSA_FAULT_WATCHDOG) f |= RT_FAULT_FEEDBACK_TIMEOUT;
    if (core & VSA_FAULT_JOINT) f |= RT_FAULT_JOINT_FAULT;
    if (core & VSA_FAULT_BAD_INPUT) f |= RT_FAULT_BAD_FEEDBACK;
    if (core & (VSA_FAULT_POS_LIMIT | VSA_FAULT_SPEED_LIMIT)) f |= RT_FAULT_LIMIT;
    if (core & VSA_FAULT_TRACKING) f |= RT_FAULT_TRACKING;
    if ((core & VSA_FAULT_HOLD_REQUEST) && G.operator_hold) f |= RT_FAULT_HOLD_REQUEST;
    if (core & VSA_FAULT_MEAS_RANGE) f |= RT_FAULT_FEEDBACK_RANGE;
    return f;
}

/* ---------------------------------------------------------------- timing */
static int64_t ts_ns(const struct timespec *t) { return (int64_t)t->tv_sec * 1000000000LL + t->tv_nsec; }
static struct timespec ns_ts(int64_t n)
{
    struct timespec t = {(time_t)(n / 1000000000LL), (long)(n % 1000000000LL)};
    return t;
}

static void hist_add(uint32_t *h, uint64_t *n, int64_t *mx, int64_t v_ns)
{
    if (v_ns < 0) v_ns = -v_ns;
    int64_t us = v_ns / 1000;
    h[us > HIST_US ? HIST_US : us]++;
    (*n)++;
    if (v_ns > *mx) *mx = v_ns;
}

static double hist_pct(const uint32_t *h, uint64_t n, double p)
{
    if (!n) return 0;
    uint64_t want = (uint64_t)(p * (double)n + 0.999999), acc = 0;
    if (want < 1) want = 1;
    for (int i = 0; i <= HIST_US; ++i) {
        acc += h[i];
        if (acc >= want) return (double)i;
    }
    return HIST_US;
}

static void setup_rt(void)
{
    if (!G.o.rt) return;
    struct sched_param sp = {.sched_priority = G.o.prio};
    int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc)
        fprintf(stderr, "vsaexec: note: SCHED_FIFO priority %d not permitted (%s): running with normal "
                        "scheduling, loop timing may suffer (run as root or with CAP_SYS_NICE, or --no-rt)\n",
                G.o.prio, strerror(rc));
    if (mlockall(MCL_CURRENT | MCL_FUTURE))
        fprintf(stderr, "vsaexec: note: mlockall not permitted (%s): memory may be paged (raise RLIMIT_MEMLOCK "
                        "or run as root, or --no-rt)\n", strerror(errno));
    /* pre-fault the stack the loop may use */
    volatile unsigned char stack[64 * 1024];
    for (size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
}

/* ---------------------------------------------------------------- CAN */
static void can_send(const vsa_proto_frame *p)
{
    struct can_frame f;
    vsa_to_can(p, &f);
    int rc = vsa_can_send(&G.can, &f);
    if (rc == 0) G.can_tx++;
    else {
        G.can_tx_fail++;
        if (G.tx_fail_run++ == 0) G.tx_fail_since = G.tick;
        G.tx_last_err = -rc;
        if (rc != -ENOBUFS && rc != -EAGAIN && G.tx_fail_run == 1) event("CAN send failed: %s", strerror(-rc));
    }
}

/* Names the first error frame of each class (linux/can/error.h); all are counted. */
static void report_error_frame(const struct can_frame *f)
{
    static const char *const cls[] = {"TX timeout", "lost arbitration", "controller problem", "protocol violation",
                                      "transceiver status", "no ACK", "bus-off", "bus error", "controller restarted"};
    uint32_t c = f->can_id & CAN_ERR_MASK, fresh = c & ~G.err_classes_seen;
    G.err_classes_seen |= c;
    for (unsigned b = 0; b < sizeof cls / sizeof cls[0]; ++b)
        if (fresh & (1u << b))
            event("CAN error frame: %s (class 0x%03x, data %02x %02x %02x %02x); error frames so far %llu%s", cls[b],
                  1u << b, f->data[0], f->data[1], f->data[2], f->data[3], (unsigned long long)G.can_err_frames,
                  (1u << b) == CAN_ERR_BUSOFF ? "" : ": counted, running on");
}

/* Drain received frames; fills fresh/fault masks of the core input. */
static void can_receive(vsa_exec_input *in, int *busoff)
{
    struct can_frame f;
    for (int n = 0; n < MAX_RX_PER_TICK; ++n) {
        int rc = vsa_can_recv(&G.can, &f);
        if (rc == 0) break;
        if (rc < 0) {
            G.can_rx_bad++;
            break;
        }
        if (f.can_id & CAN_ERR_FLAG) {
            G.can_err_frames++;
            report_error_frame(&f);
            if (f.can_id & CAN_ERR_BUSOFF) *busoff = 1;
            continue;
        }
        vsa_proto_frame p;
        if (vsa_from_can(&f, &p)) { G.can_rx_foreign++; continue; }
        unsigned j = 0;
        switch (vsa_proto_classify(p.id, &j)) {
        case VSA_PROTO_KIND_FB: {
            vsa_proto_fb fb;
            if (vsa_proto_decode_fb(&p, &j, &fb) != VSA_PROTO_OK) { G.can_rx_bad++; break; }
            G.can_rx++;
            if (G.have_fb[j] && fb.seq_echo == G.fb_seq[j] && G.fb_tick[j] + 2u * (G.o.rate_hz / G.o.cmd_hz) > G.tick) {
                /* a second answer to the same SYNC: two controllers use joint j's ID */
                if (G.can_rx_duplicate++ == 0)
                    event("joint %u: two feedback frames for SYNC %u (a duplicated node on the bus?)", j + 1, fb.seq_echo);
                G.dup_now |= 1u;
                break;
            }
            if (vsa_proto_seq_age(G.seq, fb.seq_echo) > FRESH_MAX_AGE || !G.cmd_tick) {
                G.can_rx_stale++;
                G.last_stale_tick = G.tick;
                break;
            }
            for (int k = 0; k < 2; ++k) {
                unsigned c = j + 3u * (unsigned)k;
                G.fb_pos[c] = fb.pos[k];
                if (!G.meas_init[c]) { G.meas[c] = fb.pos[k]; G.meas_init[c] = 1; }
                else G.meas[c] = vsa_proto_unwrap_near(fb.pos[k], G.meas[c]);
            }
            /* (with a duplicated node the two controllers' states alternate: not an event each time) */
            if (fb.state != G.joint_state[j] && G.have_fb[j] && !G.dup_hist[0] && !G.dup_hist[1] && !G.dup_now)
                event("joint %u: %s -> %s (faults 0x%02x)", j + 1,
                      (const char *[]){"BOOT", "DISABLED", "ENABLED", "FAULT"}[G.joint_state[j] & 3],
                      (const char *[]){"BOOT", "DISABLED", "ENABLED", "FAULT"}[fb.state & 3], fb.faults);
            G.joint_state[j] = fb.state;
            G.joint_faults[j] = fb.faults;
            G.fb_seq[j] = fb.seq_echo;
            G.fb_tick[j] = G.tick;
            G.have_fb[j] = 1;
            in->fresh_mask |= (uint8_t)(1u << j);
            break;
        }
        case VSA_PROTO_KIND_HB: {
            vsa_proto_hb hb;
            if (vsa_proto_decode_hb(&p, &j, &hb) != VSA_PROTO_OK) { G.can_rx_bad++; break; }
            G.can_rx++;
            break;
        }
        case VSA_PROTO_KIND_SYNC:
        case VSA_PROTO_KIND_CMD:
            /* another node commands this bus: a duplicated executor */
            if (G.can_rx_foreign++ == 0) event("another node sends SYNC/CMD frames (ID 0x%03x) on this bus", p.id);
            G.dup_now |= 2u;
            break;
        default:
            G.can_rx_foreign++;
            break;
        }
    }
}

static void send_commands(void)
{
    const vsa_exec_output *o = &G.out;
    uint8_t bits = 0;
    /* No CMD frames before every joint has reported: there is nothing sensible to command yet. */
    int have_all = G.have_fb[0] && G.have_fb[1] && G.have_fb[2];
    for (unsigned j = 0; j < 3; ++j) {
        vsa_proto_cmd c = {{o->pos[j], o->pos[j + 3]}, {o->vel[j], o->vel[j + 3]}};
        vsa_proto_frame p;
        vsa_proto_encode_cmd(j, &c, &p);
        if (have_all) can_send(&p);
        uint8_t r;
        if (G.resume_pending && G.joint_state[j] == VSA_PROTO_JS_FAULT) r = VSA_PROTO_REQ_RESET;
        else r = o->enable ? VSA_PROTO_REQ_ENABLE : VSA_PROTO_REQ_DISABLE;
        bits |= (uint8_t)(r << (2 * j));
    }
    vsa_proto_sync y = {(uint8_t)(G.seq + 1), {(uint8_t)(bits & 3), (uint8_t)((bits >> 2) & 3), (uint8_t)((bits >> 4) & 3)}};
    vsa_proto_frame p;
    vsa_proto_encode_sync(&y, &p);
    uint64_t fails = G.can_tx_fail;
    can_send(&p);
    G.seq = y.seq;
    if (G.can_tx_fail == fails && G.tx_fail_run) G.tx_fail_run = 0;
    for (unsigned k = 0; k < 2; ++k) G.dup_hist[k] = (uint16_t)((G.dup_hist[k] << 1) | ((G.dup_now >> k) & 1u));
    G.dup_now = 0;
    G.cmd_tick = G.tick;
    G.req_bits = bits;
    memcpy(G.sent_pos, o->pos, sizeof G.sent_pos);
    memcpy(G.sent_vel, o->vel, sizeof G.sent_vel);
}

static void send_disable(void)
{
    vsa_proto_sync y = {(uint8_t)(G.seq + 1), {VSA_PROTO_REQ_DISABLE, VSA_PROTO_REQ_DISABLE, VSA_PROTO_REQ_DISABLE}};
    vsa_proto_frame p;
    vsa_proto_encode_sync(&y, &p);
    can_send(&p);
    G.seq = y.seq;
}

/* ---------------------------------------------------------------- tables */
static void reconcile_tables(void)
{
    for (int i = 0; i < TS_SLOTS; ++i) {
        const vsa_table *t = &g_tables[i].table;
        int st = atomic_load(&g_tables[i].state);
        if (t == G.ex.table) { atomic_store(&g_tables[i].state, TS_ACTIVE); G.active_slot = i; }
        else if (t == G.ex.pending_table) atomic_store(&g_tables[i].state, TS_PENDING);
        else if (st == TS_ACTIVE || st == TS_PENDING) atomic_store(&g_tables[i].state, TS_FREE);
    }
}

/* ---------------------------------------------------------------- control */
static uint32_t req_bit(int cmd)
{
    switch (cmd) {
    case RT_CMD_START: return VSA_REQ_START;
    case RT_CMD_STOP: return VSA_REQ_STOP;
    case RT_CMD_HOLD: return VSA_REQ_HOLD;
    case RT_CMD_RESUME: return VSA_REQ_RESUME;
    case RT_CMD_PERIOD: return VSA_REQ_PERIOD;
    case RT_CMD_STOP_NOW: return VSA_REQ_STOP_NOW;
    case RT_CMD_SWAP_TABLE: return VSA_REQ_SWAP_TABLE;
    default: return 0;
    }
}

static void answer(const rt_request *rq, int ok, const char *why)
{
    rt_result r;
    r.id = rq->id;
    r.command = rq->command;
    r.accepted = ok;
    snprintf(r.reason, sizeof r.reason, "%s", ok ? "ok" : why);
    if (ok) G.ctrl_accepted++;
    else G.ctrl_rejected++;
    (void)rt_res_ring_push(&G.res, &r);
}

/* ---------------------------------------------------------------- snapshot */
static void snapshot(void)
{
    rt_snapshot *s = rt_snap_buf_back(&G.snap);
    const vsa_exec_output *o = &G.out;
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    s->utime = ts_ns(&t) / 1000;
    s->tick = G.tick;
    s->rate_hz = (int32_t)G.o.rate_hz;
    s->mode = G.run_started ? pub_mode(o->mode) : RT_MODE_INIT;
    s->phase = o->phase;
    s->cycle = o->cycles;
    s->period_s = o->rate > 0 ? 1.0 / o->rate : 0.0;
    s->period_target_s = (double)G.ex.run_period_ns * 1e-9;
    memcpy(s->cmd_pos, o->pos, sizeof s->cmd_pos);
    memcpy(s->cmd_vel, o->vel, sizeof s->cmd_vel);
    memcpy(s->meas_pos, G.meas, sizeof s->meas_pos);
    for (int c = 0; c < 6; ++c) s->track_err[c] = G.meas[c] - o->pos[c];
    s->max_abs_track_err = G.max_abs_track_err;
    s->overruns = G.overruns;
    s->max_late_us = (int32_t)(G.late_max_ns / 1000);
    s->fault_bits = pub_faults(o->faults);
    for (int j = 0; j < 3; ++j) {
        s->joint_state[j] = (int8_t)G.joint_state[j];
        s->joint_faults[j] = G.joint_faults[j];
        s->fb_tick[j] = G.fb_tick[j];
        s->fb_seq[j] = G.fb_seq[j];
    }
    memcpy(s->fb_pos, G.fb_pos, sizeof s->fb_pos);
    s->can_tx = G.can_tx;
    s->can_tx_fail = G.can_tx_fail;
    s->can_rx = G.can_rx;
    s->can_rx_stale = G.can_rx_stale;
    s->can_rx_bad = G.can_rx_bad + G.can.rx_bad;
    s->can_rx_foreign = G.can_rx_foreign;
    s->can_err_frames = G.can_err_frames;
    s->ctrl_accepted = G.ctrl_accepted;
    s->ctrl_rejected = G.ctrl_rejected;
    memcpy(s->last_event, G.last_event, sizeof s->last_event);
    s->last_event_ns = G.last_event_ns;
    s->table_crc = G.ex.table ? G.ex.table->crc : 0;
    s->table_swaps = G.ex.diag.table_swaps;
    s->table_swaps_refused = G.swaps_refused;
    s->cmd_tick = G.cmd_tick;
    s->seq = G.seq;
    s->req_bits = G.req_bits;
    memcpy(s->sent_pos, G.sent_pos, sizeof s->sent_pos);
    memcpy(s->sent_vel, G.sent_vel, sizeof s->sent_vel);
    rt_snap_buf_publish(&G.snap);
}

/* ---------------------------------------------------------------- one tick */
/* extra_req: requests from the runtime itself (autostart, bounded stop, signals). */
static void tick(int do_io, uint32_t extra_req, uint64_t extra_period_ns)
{
    vsa_exec_input in;
    memset(&in, 0, sizeof in);
    int busoff = 0;
    if (do_io) can_receive(&in, &busoff);
    memcpy(in.meas, G.meas, sizeof in.meas);
    for (int c = 0; c < 6; ++c)
        if (!G.meas_init[c]) in.meas[c] = 0.0;
    uint8_t core_mode = G.ex.mode;
    int enable_expected = core_mode == VSA_MODE_RAMP || core_mode == VSA_MODE_RUN ||
                          core_mode == VSA_MODE_STOPPING || core_mode == VSA_MODE_STOPPED;
    for (unsigned j = 0; j < 3; ++j) {
        if (!G.have_fb[j]) continue;
        if (G.joint_state[j] == VSA_PROTO_JS_FAULT) in.fault_mask |= (uint8_t)(1u << j);
        if (do_io && (in.fresh_mask & (1u << j))) {
            if (enable_expected && G.joint_state[j] != VSA_PROTO_JS_ENABLED) {
                if (++G.not_enabled[j] == ENABLE_TIMEOUT_PERIODS)
                    event("joint %u does not enable (state %u)", j + 1, G.joint_state[j]);
            } else {
                G.not_enabled[j] = 0;
            }
        }
        if (G.not_enabled[j] >= ENABLE_TIMEOUT_PERIODS) in.fault_mask |= (uint8_t)(1u << j);
    }
    if (busoff && !(G.rt_faults & RT_FAULT_CAN_BUS)) {
        G.rt_faults |= RT_FAULT_CAN_BUS;
        event("CAN bus-off reported: hold at tick %llu", (unsigned long long)G.tick);
    }
    if (G.tx_fail_run >= TX_FAIL_HOLD_PERIODS * 4 && !(G.rt_faults & RT_FAULT_CAN_BUS)) {
        G.rt_faults |= RT_FAULT_CAN_BUS;
        event("CAN transmission failing (%u frames in a row since tick %llu: %s): hold at tick %llu", G.tx_fail_run,
              (unsigned long long)G.tx_fail_since, G.tx_last_err == ENOBUFS ? "ENOBUFS, TX queue full" : strerror(G.tx_last_err),
              (unsigned long long)G.tick);
    }
    unsigned dups = (unsigned)__builtin_popcount((unsigned)(G.dup_hist[0] | G.dup_hist[1])) + (G.dup_now ? 1u : 0u);
    if (dups >= DUP_HOLD_PERIODS && !(G.rt_faults & RT_FAULT_DUPLICATE_NODE)) {
        G.rt_faults |= RT_FAULT_DUPLICATE_NODE;
        unsigned kinds = (G.dup_hist[0] || (G.dup_now & 1u) ? 1u : 0u) | (G.dup_hist[1] || (G.dup_now & 2u) ? 2u : 0u);
        event("duplicated node: %s in %u of the last 16 command periods: hold at tick %llu",
              kinds == 1 ? "a joint answered twice per SYNC" : kinds == 2 ? "SYNC/CMD frames of another executor"
                                                                   : "joints answered twice and another executor sent",
              dups, (unsigned long long)G.tick);
    }
    /* The runtime's own faults (above) hold until a RESUME clears them: asked for
     * on every tick until the core holds, so one refused where there is nothing to
     * hold yet (WAIT_FEEDBACK) holds on the core's first active tick. */
    if ((G.rt_faults & (RT_FAULT_CAN_BUS | RT_FAULT_DUPLICATE_NODE)) && G.ex.mode != VSA_MODE_HOLD)
        in.requests |= VSA_REQ_HOLD;
    in.requests |= extra_req;
    if (extra_period_ns) in.period_ns = extra_period_ns;

    /* one control request at a time */
    rt_request rq;
    int have_rq = 0;
    if (G.resume_pending) {
        int faulted = 0;
        for (unsigned j = 0; j < 3; ++j) faulted |= G.joint_state[j] == VSA_PROTO_JS_FAULT;
        if (!faulted) {
            rq = G.resume_req;
            have_rq = 1;
            G.resume_pending = 0;
            for (unsigned j = 0; j < 3; ++j) G.not_enabled[j] = 0;
        } else if (++G.resume_wait > RESUME_TIMEOUT_PERIODS * G.o.rate_hz / G.o.cmd_hz) {
            G.resume_pending = 0;
            answer(&G.resume_req, 0, "a joint controller stays in FAULT after RESET");
        }
    } else if (do_io && rt_req_ring_pop(&G.req, &rq)) {
        int faulted = 0;
        for (unsigned j = 0; j < 3; ++j) faulted |= G.joint_state[j] == VSA_PROTO_JS_FAULT;
        if (rq.command == RT_CMD_RESUME && faulted && G.ex.mode == VSA_MODE_HOLD) {
            G.resume_pending = 1;  /* RESET the controllers first (send_commands) */
            G.resume_req = rq;
            G.resume_wait = 0;
        } else {
            have_rq = 1;
        }
    }
    if (have_rq) {
        in.requests |= req_bit(rq.command);
        if (rq.command == RT_CMD_PERIOD) in.period_ns = (uint64_t)(rq.value * 1e9 + 0.5);
        if (rq.command == RT_CMD_SWAP_TABLE) in.table = &g_tables[rq.table_slot].table;
    }

    vsa_exec_step(&G.ex, &in, &G.out);
    G.tick++;
    const vsa_exec_output *o = &G.out;

    if (have_rq) {
        uint32_t bit = req_bit(rq.command);
        char why[RT_EVENT_MAX];
        int ok = (o->accepted & bit) && !(o->rejected & bit);
        snprintf(why, sizeof why, "%s", vsa_exec_strerror(o->reject_reason));
        if (rq.command == RT_CMD_SWAP_TABLE) {
            if (!ok) {
                int ch = -1;
                if (o->reject_reason == VSA_EXEC_ERR_TABLE_INCOMPATIBLE &&
                    !vsa_table_compatible(G.ex.table, in.table, G.cfg.swap_pos_tol, G.cfg.swap_slope_tol, &ch) && ch >= 0)
                    snprintf(why, sizeof why, "%s (channel phi%d at u = 0)", vsa_exec_strerror(o->reject_reason), ch + 1);
                atomic_store(&g_tables[rq.table_slot].state, TS_FREE);
                G.swaps_refused++;
                event("table swap refused: %s", why);
            } else {
                event("table swap accepted (CRC 0x%08x), switching at the cycle boundary", in.table->crc);
            }
            reconcile_tables();
        } else if (ok && (rq.command == RT_CMD_RESUME || rq.command == RT_CMD_START)) {
            G.rt_faults = 0;
            G.operator_hold = 0;
            G.max_abs_track_err = 0;
        } else if (ok && rq.command == RT_CMD_HOLD) {
            G.operator_hold = 1;
        }
        if (!ok && rq.command != RT_CMD_SWAP_TABLE) event("control command %d refused: %s", rq.command, why);
        else if (ok && rq.command == RT_CMD_PERIOD) event("period -> %.6g s", rq.value);
        answer(&rq, ok, why);
    }
    /* A watchdog trip while feedback keeps arriving, only too old: say so (FAULT_STALE). */
    if ((o->faults & VSA_FAULT_WATCHDOG) && !(G.rt_faults & RT_FAULT_STALE) && G.last_stale_tick &&
        G.tick - G.last_stale_tick <= 2u * G.cfg.watchdog_ticks) {
        G.rt_faults |= RT_FAULT_STALE;
        event("feedback arrives but is stale (older than %u command periods): delayed frames", FRESH_MAX_AGE);
    }
    if (o->table_swapped) {
        reconcile_tables();
        event("table swapped at the cycle boundary (CRC 0x%08x)", G.ex.table->crc);
    }
    if (o->mode != core_mode) {
        /* the runtime's own holds go through the core's HOLD request: name their cause instead */
        char fb[160];
        uint32_t core_f = G.operator_hold ? o->faults : (o->faults & ~VSA_FAULT_HOLD_REQUEST);
        vsa_fault_names(core_f, fb, sizeof fb);
        static const struct { uint32_t bit; const char *name; } rtn[] = {
            {RT_FAULT_CAN_BUS, "CAN_BUS"}, {RT_FAULT_STALE, "STALE"}, {RT_FAULT_DUPLICATE_NODE, "DUPLICATE_NODE"}};
        for (unsigned k = 0; k < sizeof rtn / sizeof rtn[0]; ++k)
            if (G.rt_faults & rtn[k].bit)
                snprintf(fb + strlen(fb), sizeof fb - strlen(fb), "%s%s", fb[0] ? "|" : "", rtn[k].name);
        event("mode %s -> %s%s%s", vsa_mode_name(core_mode), vsa_mode_name(o->mode), fb[0] ? " faults " : "", fb);
    }
    if (o->mode == VSA_MODE_RUN && o->cycles >= 1) {
        for (int c = 0; c < 6; ++c) {
            double e = G.meas[c] - o->pos[c];
            if (e < 0) e = -e;
            if (e > G.max_abs_track_err) G.max_abs_track_err = e;
        }
    }
    if (do_io && (G.tick % (G.o.rate_hz / G.o.cmd_hz)) == 0) send_commands();
    snapshot();
}

/* ---------------------------------------------------------------- main */
int main(int argc, char **argv)
{
    options *o = &G.o;
    o->rate_hz = 1000; o->cmd_hz = VSA_PROTO_DEFAULT_CMD_HZ; o->period_s = 2.0; o->state_rate = 50;
    o->lcm_url = "udpm://239.255.76.67:7667?ttl=0"; o->name = "vsa0"; o->watchdog_ms = 50;
    o->duration_s = -1; o->cycles = -1; o->rt = 1; o->prio = 80; o->meas_margin = 0.05;
    for (int c = 0; c < 6; ++c) o->vmax[c] = 10.0;
    enum { O_TABLE = 1, O_CAN, O_RATE, O_CMDRATE, O_PERIOD, O_VMAX, O_WD, O_TRACK, O_LCM, O_NAME, O_SRATE,
           O_WAIT, O_CYCLES, O_DUR, O_NORT, O_PRIO, O_BUS, O_QUIET, O_MARGIN, O_HELP };
    static const struct option lo[] = {
        {"table", 1, 0, O_TABLE}, {"can", 1, 0, O_CAN}, {"rate", 1, 0, O_RATE}, {"cmd-rate", 1, 0, O_CMDRATE},
        {"period", 1, 0, O_PERIOD}, {"vmax", 1, 0, O_VMAX}, {"watchdog-ms", 1, 0, O_WD},
        {"tracking-limit", 1, 0, O_TRACK}, {"lcm", 1, 0, O_LCM}, {"name", 1, 0, O_NAME},
        {"state-rate", 1, 0, O_SRATE}, {"wait-start", 0, 0, O_WAIT}, {"cycles", 1, 0, O_CYCLES},
        {"duration", 1, 0, O_DUR}, {"no-rt", 0, 0, O_NORT}, {"prio", 1, 0, O_PRIO}, {"bus-load", 0, 0, O_BUS},
        {"quiet", 0, 0, O_QUIET}, {"meas-margin", 1, 0, O_MARGIN}, {"help", 0, 0, O_HELP}, {0, 0, 0, 0}};
    int opt;
    while ((opt = getopt_long(argc, argv, "h", lo, NULL)) != -1) {
        unsigned u;
        switch (opt) {
        case O_TABLE: o->table = optarg; break;
        case O_CAN: o->can = optarg; break;
        case O_RATE: if (parse_u(optarg, &o->rate_hz)) goto bad; break;
        case O_CMDRATE: if (parse_u(optarg, &o->cmd_hz)) goto bad; break;
        case O_PERIOD: if (parse_d(optarg, &o->period_s) || !(o->period_s > 0) || o->period_s > 1e6) goto bad; break;
        case O_VMAX: {
            char *s = optarg, *e;
            int n = 0;
            double v[6];
            while (n < 6) {
                v[n] = strtod(s, &e);
                if (e == s || !(v[n] > 0) || v[n] > 1e6) goto bad;
                n++;
                if (*e == 0) break;
                if (*e != ',') goto bad;
                s = e + 1;
            }
            if (*e || (n != 1 && n != 6)) goto bad;
            for (int c = 0; c < 6; ++c) o->vmax[c] = v[n == 1 ? 0 : c];
            break;
        }
        case O_WD: if (parse_d(optarg, &o->watchdog_ms) || !(o->watchdog_ms > 0)) goto bad; break;
        case O_TRACK: if (parse_d(optarg, &o->tracking_limit) || o->tracking_limit < 0) goto bad; break;
        case O_MARGIN: if (parse_d(optarg, &o->meas_margin) || o->meas_margin < 0) goto bad; break;
        case O_LCM: o->lcm_url = optarg; break;
        case O_NAME: o->name = optarg; break;
        case O_SRATE: if (parse_d(optarg, &o->state_rate) || !(o->state_rate > 0) || o->state_rate > 1000) goto bad; break;
        case O_WAIT: o->wait_start = 1; break;
        case O_CYCLES: if (parse_u(optarg, &u)) goto bad; o->cycles = u; break;
        case O_DUR: if (parse_d(optarg, &o->duration_s) || o->duration_s < 0) goto bad; break;
        case O_NORT: o->rt = 0; break;
        case O_PRIO: if (parse_u(optarg, &u) || u > 99) goto bad; o->prio = (int)u; break;
        case O_BUS: o->bus_load_only = 1; break;
        case O_QUIET: o->quiet = 1; break;
        case O_HELP: case 'h': usage(stdout); return EXIT_OK;
        default: goto bad;
        }
        continue;
    bad:
        fprintf(stderr, "vsaexec: bad option or value%s%s\n", optarg ? ": " : "", optarg ? optarg : "");
        usage(stderr);
        return EXIT_USAGE;
    }
    if (optind != argc) { fprintf(stderr, "vsaexec: unexpected argument '%s'\n", argv[optind]); return EXIT_USAGE; }
    if (o->rate_hz % o->cmd_hz || o->cmd_hz > o->rate_hz) {
        fprintf(stderr, "vsaexec: --cmd-rate %u must divide --rate %u\n", o->cmd_hz, o->rate_hz);
        return EXIT_USAGE;
    }
    double load = vsa_proto_bus_load(o->cmd_hz, VSA_PROTO_DEFAULT_HB_HZ, VSA_PROTO_DEFAULT_BITRATE);
    if (o->bus_load_only) {
        printf("bus load (worst case 55+10n bits per frame, 1 Mbit/s): SYNC %u bit + 3 x CMD %u bit + 3 x FB %u bit "
               "at %u Hz, 3 x HB %u bit at %u Hz = %.0f bit/s = %.2f %%\n",
               vsa_proto_frame_bits(VSA_PROTO_DLC_SYNC), vsa_proto_frame_bits(VSA_PROTO_DLC_CMD),
               vsa_proto_frame_bits(VSA_PROTO_DLC_FB), o->cmd_hz, vsa_proto_frame_bits(VSA_PROTO_DLC_HB),
               VSA_PROTO_DEFAULT_HB_HZ, load * VSA_PROTO_DEFAULT_BITRATE, 100 * load);
        return EXIT_OK;
    }
    if (!o->table || !o->can) { fprintf(stderr, "vsaexec: --table and --can are required\n"); usage(stderr); return EXIT_USAGE; }
    if (strlen(o->name) == 0 || strlen(o->name) >= RT_NAME_MAX) { fprintf(stderr, "vsaexec: --name must have 1..%d characters\n", RT_NAME_MAX - 1); return EXIT_USAGE; }
    if (load > 0.6)
        fprintf(stderr, "vsaexec: WARNING: --cmd-rate %u gives a worst-case bus load of %.1f %% at 1 Mbit/s\n", o->cmd_hz, 100 * load);

    /* table: validated before anything touches the bus */
    char err[512];
    int slot = ts_load(o->table, err, sizeof err);
    if (slot < 0) { fprintf(stderr, "vsaexec: %s; nothing runs\n", err); return EXIT_TABLE; }
    atomic_store(&g_tables[slot].state, TS_ACTIVE);
    G.active_slot = slot;
    const vsa_table *tab = &g_tables[slot].table;

    vsa_exec_config_default(&G.cfg);
    G.cfg.tick_ns = (uint32_t)(1000000000u / o->rate_hz);
    G.cfg.period_ns = (uint64_t)(o->period_s * 1e9 + 0.5);
    for (int c = 0; c < 6; ++c) {
        G.cfg.vmax[c] = o->vmax[c];
        G.cfg.tracking_limit[c] = o->tracking_limit;
    }
    G.cfg.meas_margin = o->meas_margin;
    G.cfg.watchdog_ticks = (uint32_t)(o->watchdog_ms * 1e-3 * o->rate_hz + 0.5);
    if (G.cfg.watchdog_ticks < 2 * o->rate_hz / o->cmd_hz) G.cfg.watchdog_ticks = 2 * o->rate_hz / o->cmd_hz;
    int ch = -1;
    vsa_exec_status ps = vsa_exec_check_period(tab, G.cfg.vmax, G.cfg.tick_ns, G.cfg.period_ns, &ch);
    if (ps != VSA_EXEC_OK) {
        uint64_t minp = vsa_exec_min_period_ns(tab, G.cfg.vmax, G.cfg.tick_ns);
        fprintf(stderr, "vsaexec: refusing to start: period %.6g s: %s", o->period_s, vsa_exec_strerror(ps));
        if (ch >= 0)
            fprintf(stderr, " (channel phi%d needs %.4g rad/s, --vmax %.4g rad/s)", ch + 1,
                    tab->ch[ch].max_abs_slope / o->period_s, G.cfg.vmax[ch]);
        fprintf(stderr, "; the shortest period this table allows is %.6g s; nothing runs\n", (double)minp * 1e-9);
        return EXIT_START;
    }
    vsa_exec_status is = vsa_exec_init(&G.ex, &G.cfg, tab);
    if (is != VSA_EXEC_OK) { fprintf(stderr, "vsaexec: configuration refused: %s\n", vsa_exec_strerror(is)); return EXIT_USAGE; }

    /* GRND_NONBLOCK: a freshly booted VM may not have its entropy pool yet */
    if (getrandom(&G.run_id, sizeof G.run_id, GRND_NONBLOCK) != sizeof G.run_id) {
        struct timespec rt;
        clock_gettime(CLOCK_REALTIME, &rt);
        G.run_id = (int64_t)((uint64_t)ts_ns(&rt) * 0x9E3779B97F4A7C15ULL) ^ ((int64_t)getpid() << 17) ^ rt_now_ns();
    }
    G.run_id &= INT64_MAX;
    if (G.run_id == 0) G.run_id = 1;

    vsa_can_filter filt[] = {{VSA_PROTO_ID_SYNC, 0x7ff}, {0x100, 0x7fc}, {0x180, 0x7fc}, {0x700, 0x7fc}};
    int rc = vsa_can_open(&G.can, o->can, filt, sizeof filt / sizeof filt[0], 1, err, sizeof err);
    if (rc < 0) { fprintf(stderr, "vsaexec: %s\n", err); return EXIT_RUNTIME; }

    rt_snap_buf_init(&G.snap);
    rt_req_ring_init(&G.req);
    rt_res_ring_init(&G.res);
    rt_event_ring_init(&G.events);
    snapshot();
    static lcm_bridge br;
    int use_lcm = strcmp(o->lcm_url, "none") != 0;
    if (use_lcm) {
        br.url = o->lcm_url; br.name = o->name; br.run_id = G.run_id; br.state_rate = o->state_rate;
        br.snap = &G.snap; br.req = &G.req; br.res = &G.res;
        if (lcm_bridge_start(&br, err, sizeof err)) { fprintf(stderr, "vsaexec: %s\n", err); return EXIT_RUNTIME; }
    }
    atomic_init(&G.log_stop, 0);
    pthread_t logt;
    pthread_create(&logt, NULL, log_thread, NULL);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    fprintf(stderr, "vsaexec: %s: table %s (%u knots, CRC 0x%08x), period %.6g s, loop %u Hz, CAN %s at %u Hz "
                    "(bus load %.1f %%), LCM %s, run_id %lld\n",
            o->name, o->table, tab->knot_count, tab->crc, o->period_s, o->rate_hz, o->can, o->cmd_hz, 100 * load,
            use_lcm ? o->lcm_url : "off", (long long)G.run_id);
    setup_rt();

    const int64_t tick_ns = G.cfg.tick_ns;
    struct timespec now_ts;
    clock_gettime(CLOCK_MONOTONIC, &now_ts);
    int64_t t0 = ts_ns(&now_ts), deadline = t0 + tick_ns, prev_wake = 0;
    int64_t end_ns = o->duration_s >= 0 ? t0 + (int64_t)(o->duration_s * 1e9) : INT64_MAX;
    int started = 0, stop_requested = 0, signal_seen = 0, exit_code = EXIT_OK, stopping_for_exit = 0;
    int64_t signal_deadline = 0, hold_since = 0, wait_since = 0;
    int reached_run = 0, wait_reported = 0;
    const char *end_reason = "running";
    G.run_started = 1;
    vsa_rt_in_loop = 1;
    for (;;) {
        struct timespec d = ns_ts(deadline);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &d, NULL) == EINTR && !g_signals) {}
        clock_gettime(CLOCK_MONOTONIC, &now_ts);
        int64_t now = ts_ns(&now_ts);
        int64_t late = now - deadline;
        hist_add(G.late_hist, &G.late_n, &G.late_max_ns, late);
        if (prev_wake) hist_add(G.perr_hist, &G.perr_n, &G.perr_max_ns, (now - prev_wake) - tick_ns);
        prev_wake = now;
        uint64_t missed = late > 0 ? (uint64_t)(late / tick_ns) : 0;
        if (missed > 1000) {
            G.overruns += missed;
            G.rebases++;
            event("loop stalled for %lld ms: schedule re-based", (long long)(late / 1000000));
            deadline = now;
            missed = 0;
        } else if (missed) {
            G.overruns += missed;
            for (uint64_t m = 0; m < missed; ++m) tick(0, 0, 0);  /* catch up: phase stays on the clock */
            deadline += (int64_t)missed * tick_ns;
        }

        uint32_t extra = 0;
        if (!started && !o->wait_start) { extra |= VSA_REQ_START; started = 1; }
        if (g_signals && !signal_seen) {
            signal_seen = 1;
            signal_deadline = now + 3000000000LL;
            end_reason = "signal";
            extra |= VSA_REQ_STOP_NOW;
            stopping_for_exit = 1;
            if (G.out.faults) exit_code = EXIT_FAULT;
        }
        if (o->cycles > 0 && !stop_requested && G.out.mode == VSA_MODE_RUN &&
            vsa_exec_stop_boundary(&G.ex) >= (uint64_t)o->cycles) {
            /* the core's STOP stands exactly at u = 0 of that boundary (vsa_exec.h) */
            extra |= VSA_REQ_STOP;
            stop_requested = 1;
        }
        tick(1, extra, 0);

        /* ends */
        if (extra & VSA_REQ_START && (G.out.rejected & VSA_REQ_START)) {
            fprintf(stderr, "vsaexec: refusing to start: %s\n", vsa_exec_strerror(G.out.reject_reason));
            exit_code = EXIT_START; end_reason = "start_refused"; break;
        }
        if (!o->wait_start && started && G.out.mode == VSA_MODE_IDLE && !stopping_for_exit && G.tick > 1 &&
            (G.out.rejected & VSA_REQ_START)) {
            fprintf(stderr, "vsaexec: refusing to start: %s\n", vsa_exec_strerror(G.out.reject_reason));
            exit_code = EXIT_START; end_reason = "start_refused"; break;
        }
        if (stopping_for_exit && (G.out.mode == VSA_MODE_IDLE || G.out.mode == VSA_MODE_STOPPED)) break;
        if (signal_seen && (g_signals > 1 || now > signal_deadline)) break;
        if (stop_requested && G.out.mode == VSA_MODE_STOPPED) { end_reason = "cycles_done"; break; }
        if (G.out.mode == VSA_MODE_RUN) reached_run = 1;
        if (o->cycles > 0 && G.out.mode == VSA_MODE_HOLD && !hold_since) hold_since = now;
        if (o->cycles > 0 && hold_since && now - hold_since > 500000000LL) {
            end_reason = "hold"; exit_code = EXIT_FAULT; break;  /* a bounded run that cannot complete */
        }
        if (G.out.mode == VSA_MODE_WAIT_FEEDBACK) {
            if (!wait_since) wait_since = now;
            if (now - wait_since > 1000000000LL && !wait_reported) {
                char who[16] = "";
                for (unsigned j = 0; j < 3; ++j)
                    if (G.ex.fb_age[j] > G.cfg.watchdog_ticks || !(G.ex.fb_seen & (1u << j)))
                        snprintf(who + strlen(who), sizeof who - strlen(who), "%s%u", who[0] ? "," : "", j + 1);
                event("still waiting for fresh feedback from joint(s) %s after 1 s (stale frames so far: %llu)",
                      who[0] ? who : "?", (unsigned long long)G.can_rx_stale);
                wait_reported = 1;
            }
        } else {
            wait_since = 0;
        }
        if (now >= end_ns) { end_reason = "duration"; if (G.out.faults) exit_code = EXIT_FAULT; break; }
        deadline += tick_ns;
    }
    vsa_rt_in_loop = 0;
    if (!strcmp(end_reason, "cycles_done") && G.out.faults) exit_code = EXIT_FAULT;
    if ((o->cycles > 0 || o->duration_s >= 0) && !reached_run && exit_code == EXIT_OK && !signal_seen) {
        exit_code = EXIT_FAULT;  /* a bounded run that never reached RUN */
        if (!strcmp(end_reason, "duration")) end_reason = "duration_not_run";
    }
    if (G.out.mode == VSA_MODE_HOLD && exit_code == EXIT_OK) exit_code = EXIT_FAULT;
    send_disable();
    snapshot();
    if (use_lcm) lcm_bridge_stop(&br);
    atomic_store(&G.log_stop, 1);
    pthread_join(logt, NULL);

    char fnames[160];
    int32_t pf = pub_faults(G.out.faults);
    vsa_fault_names(G.out.faults, fnames, sizeof fnames);
    printf("vsaexec: summary exit=%d end=%s mode=%s ticks=%llu cycles=%llu phase=%.6f overruns=%llu rebases=%llu "
           "late_p50_us=%.0f late_p99_us=%.0f late_max_us=%.0f period_err_p50_us=%.0f period_err_p99_us=%.0f "
           "period_err_max_us=%.0f cycles_equiv=%.4f max_track_err=%.6g faults=0x%x core_faults=%s can_tx=%llu can_tx_fail=%llu "
           "can_rx=%llu rx_stale=%llu rx_bad=%llu rx_foreign=%llu rx_filtered=%llu rx_duplicate=%llu err_frames=%llu ctrl_accepted=%llu "
           "ctrl_rejected=%llu swaps=%llu swaps_refused=%llu bus_load=%.4f run_id=%lld\n",
           exit_code, end_reason, vsa_mode_name(G.out.mode), (unsigned long long)G.tick,
           (unsigned long long)G.out.cycles, G.out.phase, (unsigned long long)G.overruns,
           (unsigned long long)G.rebases, hist_pct(G.late_hist, G.late_n, 0.5), hist_pct(G.late_hist, G.late_n, 0.99),
           (double)G.late_max_ns / 1000, hist_pct(G.perr_hist, G.perr_n, 0.5), hist_pct(G.perr_hist, G.perr_n, 0.99),
           (double)G.perr_max_ns / 1000, (double)G.out.cycles + G.out.phase, G.max_abs_track_err, (unsigned)pf, G.out.faults ? fnames : "none",
           (unsigned long long)G.can_tx, (unsigned long long)G.can_tx_fail, (unsigned long long)G.can_rx,
           (unsigned long long)G.can_rx_stale, (unsigned long long)(G.can_rx_bad + G.can.rx_bad),
           (unsigned long long)G.can_rx_foreign, (unsigned long long)G.can.rx_filtered,
           (unsigned long long)G.can_rx_duplicate,
           (unsigned long long)G.can_err_frames, (unsigned long long)G.ctrl_accepted,
           (unsigned long long)(G.ctrl_rejected + (use_lcm ? atomic_load(&br.rejected) : 0)),
           (unsigned long long)G.ex.diag.table_swaps,
           (unsigned long long)(G.swaps_refused + (use_lcm ? atomic_load(&br.swaps_refused) : 0)), load,
           (long long)G.run_id);
    fflush(stdout);
    vsa_can_close(&G.can);
    return exit_code;
}
