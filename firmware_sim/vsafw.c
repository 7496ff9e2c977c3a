/*
 * vsafw -- simulated joint controllers (three joints, each a primary and a VSA
 * actuator) on a CAN transport, for the hardware-in-the-loop tests (spec
 * SYSTEM.md "firmware_sim"; protocol: executor/protocol/PROTOCOL.md).
 *
 * Per actuator: a target that follows the commands applied at SYNC (extrapolated
 * with the feed-forward speed until the next SYNC), and a first-order lag toward
 * it with a speed limit and position limits. Per joint: the enable state machine
 * (BOOT, DISABLED, ENABLED, FAULT), feedback at each SYNC, heartbeat, watchdog on
 * SYNC, following-error detection. Fault injection from the command line.
 * See firmware_sim/README.md for the options and the summary line.
 */
#include "../executor/core/protocol.h"
#include "can_transport.h"
#include "frame_conv.h"

#include <errno.h>
#include <getopt.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#define NJ 3
#define NCH 6
#define ALLJ 0x7u

typedef struct {
    double x, v;            /* position (unwrapped), speed */
    double target, ff;      /* target at last SYNC, feed-forward speed */
    double vmax, pmin, pmax;
    double stuck_at;        /* time from which it does not move (<0: never) */
    double fb_offset_at;    /* time from which its feedback is off by fb_offset (<0: never) */
    double fb_offset;
} actuator;

typedef struct {
    int state;
    uint8_t faults;         /* latched + this period's warnings */
    uint8_t latched;
    int have_cmd;           /* fresh CMD since the last SYNC */
    vsa_proto_cmd cmd;
    double last_sync;       /* time of the last SYNC (s) */
    int seen_sync;
    uint8_t hb_counter;
    /* fault injection */
    double silence_after;   /* <0 never */
    double fault_at;        /* <0 never */
    double fault_until;     /* the flag clears at this time (<0: never) */
    double drop;            /* probability of dropping each FB/HB */
    double delay_s;
} joint;

typedef struct { double due; struct can_frame f; } delayed;
#define DQ 4096

static struct {
    vsa_can can;
    actuator a[NCH];
    joint j[NJ];
    double tau, follow_limit, cmd_timeout, cmd_period, hb_period, boot_time;
    double duration;
    double faults_after;    /* --drop and --delay act from this time on */
    unsigned long long rng;
    delayed dq[DQ];
    size_t dq_head, dq_len;
    /* counters */
    unsigned long long syncs, cmds, fb_sent, fb_dropped, fb_delayed, hb_sent, rx_other, rx_bad, tx_fail, dq_overflow;
    unsigned long long transitions;
} S;

static volatile sig_atomic_t stop_flag;
static void on_sig(int s) { (void)s; stop_flag = 1; }

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double urand(void)
{   /* xorshift64*, seeded from --seed */
    S.rng ^= S.rng >> 12; S.rng ^= S.rng << 25; S.rng ^= S.rng >> 27;
    return (double)((S.rng * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

static const char *state_name(int s)
{
    static const char *n[] = {"BOOT", "DISABLED", "ENABLED", "FAULT"};
    return (s >= 0 && s <= 3) ? n[s] : "?";
}

static void send_now(const struct can_frame *f)
{
    int rc = vsa_can_send(&S.can, f);
    if (rc < 0) S.tx_fail++;
}

/* Send a frame of joint jj subject to its drop/delay injection. Returns 1 if it left or was queued. */
static int emit(unsigned jj, const vsa_proto_frame *p, double t)
{
    joint *J = &S.j[jj];
    if (J->silence_after >= 0 && t >= J->silence_after) return 0;
    if (t < S.faults_after) { struct can_frame f0; vsa_to_can(p, &f0); send_now(&f0); return 1; }
    if (J->drop > 0 && urand() < J->drop) { S.fb_dropped++; return 0; }
    struct can_frame f;
    vsa_to_can(p, &f);
    if (J->delay_s > 0) {
        if (S.dq_len == DQ) { S.dq_overflow++; return 0; }
        delayed *d = &S.dq[(S.dq_head + S.dq_len++) % DQ];
        d->due = t + J->delay_s;
        d->f = f;
        S.fb_delayed++;
        return 1;
    }
    send_now(&f);
    return 1;
}

static void flush_delayed(double t)
{
    while (S.dq_len && S.dq[S.dq_head].due <= t) {
        send_now(&S.dq[S.dq_head].f);
        S.dq_head = (S.dq_head + 1) % DQ;
        S.dq_len--;
    }
}

static void set_state(unsigned jj, int st)
{
    if (S.j[jj].state != st) S.transitions++;
    S.j[jj].state = st;
}

static void hold_still(unsigned jj)
{
    for (int k = 0; k < 2; ++k) {
        actuator *A = &S.a[jj + 3u * (unsigned)k];
        A->target = A->x; A->ff = 0; A->v = 0;
    }
}

static void raise_fault(unsigned jj, uint8_t bits)
{
    S.j[jj].latched |= bits;
    S.j[jj].faults |= bits;
    if (S.j[jj].state != VSA_PROTO_JS_FAULT) { set_state(jj, VSA_PROTO_JS_FAULT); hold_still(jj); }
}

/* Advance the dynamics from t0 to t1 in steps of at most 0.25 ms. */
static void integrate(double t0, double t1)
{
    while (t0 < t1) {
        double dt = t1 - t0 > 0.00025 ? 0.00025 : t1 - t0;
        double tm = t0 + dt;
        for (unsigned c = 0; c < NCH; ++c) {
            actuator *A = &S.a[c];
            unsigned jj = c % NJ;
            joint *J = &S.j[jj];
            if (A->stuck_at >= 0 && tm >= A->stuck_at) { A->v = 0; continue; }
            double goal = A->target, ff = 0;
            if (J->state == VSA_PROTO_JS_ENABLED) {
                double since = tm - J->last_sync;
                /* extrapolate at most 1.5 command periods: no runaway when SYNCs are late */
                if (since > 1.5 * S.cmd_period) since = 1.5 * S.cmd_period;
                goal = A->target + A->ff * since;
                ff = A->ff;
            }
            double v = (goal - A->x) / S.tau + ff;
            if (v > A->vmax) { v = A->vmax; J->faults |= VSA_PROTO_FAULT_SPEED_LIMIT; }
            if (v < -A->vmax) { v = -A->vmax; J->faults |= VSA_PROTO_FAULT_SPEED_LIMIT; }
            A->v = v;
            A->x += v * dt;
            if (A->x > A->pmax) { A->x = A->pmax; A->v = 0; }
            if (A->x < A->pmin) { A->x = A->pmin; A->v = 0; }
        }
        t0 = tm;
    }
    for (unsigned jj = 0; jj < NJ; ++jj) {
        joint *J = &S.j[jj];
        if (J->fault_at >= 0 && t1 >= J->fault_at && (J->fault_until < 0 || t1 < J->fault_until) &&
            !(J->latched & VSA_PROTO_FAULT_FLAG))
            raise_fault(jj, VSA_PROTO_FAULT_FLAG);
        if (J->state == VSA_PROTO_JS_ENABLED) {
            for (int k = 0; k < 2; ++k) {
                actuator *A = &S.a[jj + 3u * (unsigned)k];
                double e = A->target - A->x;
                if (e > S.follow_limit || e < -S.follow_limit) raise_fault(jj, VSA_PROTO_FAULT_FOLLOWING);
            }
        }
        if (J->state == VSA_PROTO_JS_BOOT && t1 >= S.boot_time) set_state(jj, VSA_PROTO_JS_DISABLED);
    }
}

/* SYNC watchdog: called after the receive queue is drained, so a simulator that
 * was itself descheduled does not blame the executor for frames it has not read. */
static void check_sync_timeout(double t)
{
    for (unsigned jj = 0; jj < NJ; ++jj) {
        joint *J = &S.j[jj];
        if (J->state == VSA_PROTO_JS_ENABLED && J->seen_sync && t - J->last_sync > S.cmd_timeout)
            raise_fault(jj, VSA_PROTO_FAULT_CMD_TIMEOUT);
    }
}

static double clamp_target(actuator *A, double x, joint *J)
{
    if (x > A->pmax) { J->faults |= VSA_PROTO_FAULT_POS_LIMIT; return A->pmax; }
    if (x < A->pmin) { J->faults |= VSA_PROTO_FAULT_POS_LIMIT; return A->pmin; }
    return x;
}

static void on_sync(const vsa_proto_sync *y, double t)
{
    S.syncs++;
    for (unsigned jj = 0; jj < NJ; ++jj) {
        joint *J = &S.j[jj];
        if (J->silence_after >= 0 && t >= J->silence_after) continue;  /* a dead controller */
        J->last_sync = t;
        J->seen_sync = 1;
        uint8_t req = y->req[jj];
        switch (J->state) {
        case VSA_PROTO_JS_DISABLED:
            if (req == VSA_PROTO_REQ_ENABLE && J->have_cmd) set_state(jj, VSA_PROTO_JS_ENABLED);
            break;
        case VSA_PROTO_JS_ENABLED:
            if (req == VSA_PROTO_REQ_DISABLE) { set_state(jj, VSA_PROTO_JS_DISABLED); hold_still(jj); }
            break;
        case VSA_PROTO_JS_FAULT:
            if (req == VSA_PROTO_REQ_RESET &&
                !(J->fault_at >= 0 && t >= J->fault_at && (J->fault_until < 0 || t < J->fault_until))) {
                J->latched = 0;
                set_state(jj, VSA_PROTO_JS_DISABLED);
                hold_still(jj);
            }
            break;
        default: break;
        }
        if (J->state == VSA_PROTO_JS_ENABLED) {
            if (J->have_cmd) {
                for (int k = 0; k < 2; ++k) {
                    actuator *A = &S.a[jj + 3u * (unsigned)k];
                    A->target = clamp_target(A, vsa_proto_unwrap_near(J->cmd.pos[k], A->target), J);
                    A->ff = J->cmd.vel[k];
                    if (A->ff > A->vmax || A->ff < -A->vmax) J->faults |= VSA_PROTO_FAULT_SPEED_LIMIT;
                }
            } else {
                J->faults |= VSA_PROTO_FAULT_STALE_CMD;
                for (int k = 0; k < 2; ++k) S.a[jj + 3u * (unsigned)k].ff = 0;
            }
        }
        J->have_cmd = 0;
        vsa_proto_fb fb;
        for (int k = 0; k < 2; ++k) {
            const actuator *A = &S.a[jj + 3u * (unsigned)k];
            fb.pos[k] = A->x + (A->fb_offset_at >= 0 && t >= A->fb_offset_at ? A->fb_offset : 0.0);
        }
        fb.seq_echo = y->seq;
        fb.state = (uint8_t)J->state;
        fb.faults = (uint8_t)(J->faults | J->latched);
        vsa_proto_frame p;
        vsa_proto_encode_fb(jj, &fb, &p);
        if (emit(jj, &p, t)) S.fb_sent++;
        J->faults = 0;   /* warnings describe one period */
    }
}

static void on_frame(const struct can_frame *f, double t)
{
    vsa_proto_frame p;
    if (vsa_from_can(f, &p)) { S.rx_other++; return; }
    unsigned jj = 0;
    switch (vsa_proto_classify(p.id, &jj)) {
    case VSA_PROTO_KIND_SYNC: {
        vsa_proto_sync y;
        if (vsa_proto_decode_sync(&p, &y)) { S.rx_bad++; return; }
        on_sync(&y, t);
        break;
    }
    case VSA_PROTO_KIND_CMD: {
        vsa_proto_cmd c;
        if (vsa_proto_decode_cmd(&p, &jj, &c)) { S.rx_bad++; S.j[jj].faults |= VSA_PROTO_FAULT_BAD_FRAME; return; }
        if (S.j[jj].silence_after >= 0 && t >= S.j[jj].silence_after) return;
        S.j[jj].cmd = c;
        S.j[jj].have_cmd = 1;
        S.cmds++;
        break;
    }
    default:
        S.rx_other++;  /* FB/HB of others (a duplicated node) or foreign IDs */
        break;
    }
}

static void usage(FILE *o)
{
    fprintf(o,
"usage: vsafw --can SPEC [options] [fault injection]\n"
"Simulates the three joint controllers of the VSA arm (protocol: executor/protocol/PROTOCOL.md).\n"
"  --can SPEC            SocketCAN interface (vcan0) or user-space loopback loop:NAME\n"
"  --duration S          exit after S seconds (default: run until SIGINT/SIGTERM)\n"
"  --init P1,..,P6       initial actuator positions, rad (default 0)\n"
"  --speed-limit V       speed limit of every actuator, rad/s (default 10)\n"
"  --pos-limit CH:MIN:MAX  position limits of channel CH (1..6), rad (default: none)\n"
"  --lag TAU             first-order lag time constant, s (default 0.005)\n"
"  --follow-limit E      following-error fault threshold, rad (default 0.3)\n"
"  --cmd-rate HZ         expected SYNC rate, sets the 10-period SYNC timeout (default 500)\n"
"  --hb-rate HZ          heartbeat rate (default 10)\n"
"  --seed N              random seed for --drop (default 1)\n"
"  --no-rt               do not ask for SCHED_FIFO (priority 70) and mlockall; without\n"
"                        them a loaded host can delay feedback beyond the executor's watchdog\n"
"fault injection (J = joint 1..3; without @J: all joints):\n"
"  --drop P[@J]          drop each feedback/heartbeat frame with probability P\n"
"  --delay MS[@J]        delay feedback/heartbeat frames by MS milliseconds\n"
"  --faults-after T      --drop and --delay start T seconds after start (default 0)\n"
"  --silence-after S[@J] the controller goes silent (sends nothing, ignores the bus) after S s\n"
"  --stuck CH[:T]        actuator channel CH (1..6) stops moving at T s (default 0)\n"
"  --fault-flag J[:T[:D]] joint J raises its fault flag at T s (default 0) for D s (default: for good);\n"
"                        the latched FAULT then needs a RESET (the executor's resume)\n"
"  --fb-offset CH:T:OFF  from T s on, channel CH (1..6) reports its position OFF rad off (a sensor\n"
"                        fault: the actuator itself moves as commanded)\n"
"  --joints LIST         simulate only these joints (e.g. 2 or 1,3); the others are absent. With\n"
"                        a second vsafw on the bus: a duplicated node\n"
"examples:\n"
"  vsafw --can vcan0\n"
"  vsafw --can loop:bus0 --duration 10 --init 0.1,0.2,0.3,0,0,0\n"
"  vsafw --can loop:bus0 --silence-after 2@3 --drop 0.05\n"
"On exit prints one line: 'vsafw: summary k=v ...' (see firmware_sim/README.md).\n"
"exit status: 0 normal end, 1 runtime error (CAN open/IO), 2 usage error\n");
}

static int parse_joint_suffix(char *arg, unsigned *mask)
{
    char *at = strchr(arg, '@');
    *mask = ALLJ;
    if (!at) return 0;
    *at = 0;
    long jn = strtol(at + 1, NULL, 10);
    if (jn < 1 || jn > 3) return -1;
    *mask = 1u << (jn - 1);
    return 0;
}

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end) return -1;
    *out = v;
    return 0;
}

int main(int argc, char **argv)
{
    const char *spec = NULL;
    double speed = 10.0, cmd_rate = 500, hb_rate = 10;
    int rt = 1;
    S.tau = 0.005; S.follow_limit = 0.3; S.duration = -1; S.rng = 1; S.boot_time = 0.05;
    for (unsigned c = 0; c < NCH; ++c) { S.a[c].pmin = -1e6; S.a[c].pmax = 1e6; S.a[c].stuck_at = -1; S.a[c].fb_offset_at = -1; }
    unsigned present = ALLJ;
    for (unsigned jj = 0; jj < NJ; ++jj) { S.j[jj].silence_after = -1; S.j[jj].fault_at = -1; S.j[jj].fault_until = -1; }
    enum { O_CAN = 1, O_DUR, O_INIT, O_SPEED, O_PLIM, O_LAG, O_FOLLOW, O_CMDRATE, O_HBRATE, O_SEED,
           O_DROP, O_DELAY, O_SILENCE, O_STUCK, O_FAULT, O_FAFTER, O_NORT, O_FBOFF, O_JOINTS, O_HELP };
    static const struct option opts[] = {
        {"can", required_argument, 0, O_CAN}, {"duration", required_argument, 0, O_DUR},
        {"init", required_argument, 0, O_INIT}, {"speed-limit", required_argument, 0, O_SPEED},
        {"pos-limit", required_argument, 0, O_PLIM}, {"lag", required_argument, 0, O_LAG},
        {"follow-limit", required_argument, 0, O_FOLLOW}, {"cmd-rate", required_argument, 0, O_CMDRATE},
        {"hb-rate", required_argument, 0, O_HBRATE}, {"seed", required_argument, 0, O_SEED},
        {"drop", required_argument, 0, O_DROP}, {"delay", required_argument, 0, O_DELAY},
        {"silence-after", required_argument, 0, O_SILENCE}, {"stuck", required_argument, 0, O_STUCK},
        {"fault-flag", required_argument, 0, O_FAULT}, {"faults-after", required_argument, 0, O_FAFTER},
        {"no-rt", no_argument, 0, O_NORT}, {"fb-offset", required_argument, 0, O_FBOFF},
        {"joints", required_argument, 0, O_JOINTS}, {"help", no_argument, 0, O_HELP}, {0, 0, 0, 0}};
    int o;
    double init[NCH] = {0};
    while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        char buf[128];
        unsigned mask;
        double v, t;
        switch (o) {
        case O_CAN: spec = optarg; break;
        case O_DUR: if (parse_double(optarg, &S.duration) || S.duration < 0) goto bad; break;
        case O_INIT: {
            char *s = optarg;
            for (int c = 0; c < NCH; ++c) {
                char *end;
                init[c] = strtod(s, &end);
                if (end == s || (c < NCH - 1 && *end != ',') || (c == NCH - 1 && *end)) goto bad;
                s = end + 1;
            }
            break;
        }
        case O_SPEED: if (parse_double(optarg, &speed) || !(speed > 0)) goto bad; break;
        case O_PLIM: {
            int ch; double lo, hi;
            if (sscanf(optarg, "%d:%lf:%lf", &ch, &lo, &hi) != 3 || ch < 1 || ch > 6 || !(lo < hi)) goto bad;
            S.a[ch - 1].pmin = lo; S.a[ch - 1].pmax = hi;
            break;
        }
        case O_NORT: rt = 0; break;
        case O_FAFTER: if (parse_double(optarg, &S.faults_after) || S.faults_after < 0) goto bad; break;
        case O_LAG: if (parse_double(optarg, &S.tau) || !(S.tau > 0)) goto bad; break;
        case O_FOLLOW: if (parse_double(optarg, &S.follow_limit) || !(S.follow_limit > 0)) goto bad; break;
        case O_CMDRATE: if (parse_double(optarg, &cmd_rate) || !(cmd_rate > 0)) goto bad; break;
        case O_HBRATE: if (parse_double(optarg, &hb_rate) || !(hb_rate > 0)) goto bad; break;
        case O_SEED: S.rng = strtoull(optarg, NULL, 10) * 0x9E3779B97F4A7C15ULL + 1; break;
        case O_DROP: case O_DELAY: case O_SILENCE:
            snprintf(buf, sizeof buf, "%s", optarg);
            if (parse_joint_suffix(buf, &mask) || parse_double(buf, &v) || v < 0) goto bad;
            if (o == O_DROP && v > 1) goto bad;
            for (unsigned jj = 0; jj < NJ; ++jj) {
                if (!(mask & (1u << jj))) continue;
                if (o == O_DROP) S.j[jj].drop = v;
                else if (o == O_DELAY) S.j[jj].delay_s = v / 1000.0;
                else S.j[jj].silence_after = v;
            }
            break;
        case O_STUCK: case O_FAULT: {
            int n; t = 0;
            double dur = -1;
            char tail;
            int k = sscanf(optarg, "%d:%lf:%lf%c", &n, &t, &dur, &tail);
            if (k < 1 || k > 3 || t < 0 || (k == 3 && !(dur > 0))) goto bad;
            if (o == O_STUCK) { if (n < 1 || n > 6 || k == 3) goto bad; S.a[n - 1].stuck_at = t; }
            else { if (n < 1 || n > 3) goto bad; S.j[n - 1].fault_at = t; S.j[n - 1].fault_until = k == 3 ? t + dur : -1; }
            break;
        }
        case O_FBOFF: {
            int ch; double off;
            char tail;
            if (sscanf(optarg, "%d:%lf:%lf%c", &ch, &t, &off, &tail) != 3 || ch < 1 || ch > 6 || t < 0 ||
                !(off == off))
                goto bad;
            S.a[ch - 1].fb_offset_at = t;
            S.a[ch - 1].fb_offset = off;
            break;
        }
        case O_JOINTS: {
            present = 0;
            for (const char *q = optarg; *q; ++q) {
                if (*q >= '1' && *q <= '3' && (q[1] == ',' || q[1] == 0)) present |= 1u << (*q - '1');
                else if (*q != ',') goto bad;
            }
            if (!present) goto bad;
            break;
        }
        case O_HELP: case 'h': usage(stdout); return 0;
        default: goto bad;
        }
        continue;
    bad:
        fprintf(stderr, "vsafw: bad option or value (%s%s)\n", optarg ? "argument " : "", optarg ? optarg : "");
        usage(stderr);
        return 2;
    }
    if (!spec || optind != argc) { usage(stderr); return 2; }
    for (unsigned jj = 0; jj < NJ; ++jj)
        if (!(present & (1u << jj))) S.j[jj].silence_after = 0;  /* absent: silent from the start */
    S.cmd_timeout = VSA_PROTO_CMD_TIMEOUT_PERIODS / cmd_rate;
    S.cmd_period = 1.0 / cmd_rate;
    S.hb_period = 1.0 / hb_rate;
    for (unsigned c = 0; c < NCH; ++c) {
        S.a[c].vmax = speed;
        S.a[c].x = S.a[c].target = init[c];
        if (init[c] < S.a[c].pmin || init[c] > S.a[c].pmax) { fprintf(stderr, "vsafw: --init outside --pos-limit\n"); return 2; }
    }
    /* Receive only what a controller listens to: SYNC and CMD; FB/HB too, to detect a duplicated node. */
    vsa_can_filter filt[] = {{VSA_PROTO_ID_SYNC, 0x7ff}, {0x100, 0x7fc}, {0x180, 0x7fc}, {0x700, 0x7fc}};
    char err[256];
    int rc = vsa_can_open(&S.can, spec, filt, sizeof filt / sizeof filt[0], 0, err, sizeof err);
    if (rc < 0) { fprintf(stderr, "vsafw: %s\n", err); return 1; }
    signal(SIGINT, on_sig);
    signal(SIGTERM, on_sig);
    if (rt) {
        struct sched_param sp = {.sched_priority = 70};
        int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
        if (e) fprintf(stderr, "vsafw: note: SCHED_FIFO not permitted (%s): normal scheduling (--no-rt to silence)\n", strerror(e));
        else if (mlockall(MCL_CURRENT | MCL_FUTURE)) fprintf(stderr, "vsafw: note: mlockall: %s\n", strerror(errno));
    }

    double t0 = now_s(), last = 0, next_hb = 0;
    while (!stop_flag) {
        double t = now_s() - t0;
        if (S.duration >= 0 && t >= S.duration) break;
        integrate(last, t);
        last = t;
        flush_delayed(t);
        if (t >= next_hb) {
            for (unsigned jj = 0; jj < NJ; ++jj) {
                vsa_proto_hb hb = {(uint8_t)S.j[jj].state, S.j[jj].hb_counter++};
                vsa_proto_frame p;
                vsa_proto_encode_hb(jj, &hb, &p);
                if (emit(jj, &p, t)) S.hb_sent++;
            }
            next_hb += S.hb_period;
        }
        struct pollfd pfd = {S.can.fd, POLLIN, 0};
        int pr = poll(&pfd, 1, 1);
        if (pr < 0 && errno != EINTR) { perror("vsafw: poll"); return 1; }
        struct can_frame f;
        while ((rc = vsa_can_recv(&S.can, &f)) == 1) {
            double tr = now_s() - t0;
            integrate(last, tr);
            last = tr;
            on_frame(&f, tr);
        }
        if (rc < 0) { fprintf(stderr, "vsafw: recv: %s\n", strerror(-rc)); return 1; }
        check_sync_timeout(now_s() - t0);
    }
    double t = now_s() - t0;
    printf("vsafw: summary duration_s=%.3f syncs=%llu cmds=%llu fb_sent=%llu fb_dropped=%llu fb_delayed=%llu "
           "hb_sent=%llu rx_bad=%llu rx_other=%llu tx_fail=%llu transitions=%llu states=%s,%s,%s "
           "faults=0x%02x,0x%02x,0x%02x pos=%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n",
           t, S.syncs, S.cmds, S.fb_sent, S.fb_dropped, S.fb_delayed, S.hb_sent, S.rx_bad, S.rx_other,
           S.tx_fail, S.transitions, state_name(S.j[0].state), state_name(S.j[1].state), state_name(S.j[2].state),
           S.j[0].latched, S.j[1].latched, S.j[2].latched,
           S.a[0].x, S.a[1].x, S.a[2].x, S.a[3].x, S.a[4].x, S.a[5].x);
    vsa_can_close(&S.can);
    return 0;
}
