/*
 * vsafw -- the Linux shell of the simulated VSA joint drives (spec SYSTEM.md
 * "firmware_sim"; protocol executor/protocol/PROTOCOL.md): one process runs
 * the drives of joints 1..3 (drive.c, portable: CANopen device, two CiA 402
 * axes in CSP, actuator dynamics, fault injection) on one CAN transport. This
 * file owns what is not portable: options, the EDS file, the clock, the
 * transport, frames dropped or delayed on the way out, the summary line.
 * See firmware_sim/README.md.
 */
#include "can_transport.h"
#include "cli_args.h"
#include "drive.h"
#include "frame_conv.h"

#include "../executor/canopen/co_402.h"
#include "../executor/canopen/co_names.h"
#include "../executor/core/vsa_units.h"

#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#define NJ 3
#define ALLJ 0x7u
#define EDS_MAX (256 * 1024)

typedef struct { double due; struct can_frame f; } delayed;
#define DQ 4096

typedef struct {
    double silence_after;   /* < 0 never */
    double drop, delay_s;   /* TPDOs and heartbeats */
} link_faults;

static struct {
    vsa_can can;
    drive d[NJ];
    link_faults lf[NJ];
    unsigned present;
    co_txq q;
    double faults_after;
    unsigned long long rng;
    delayed dq[DQ];
    size_t dq_head, dq_len;
    unsigned long long fb_sent, fb_dropped, fb_delayed, hb_sent, rx, rx_other, tx_fail, dq_overflow;
    char eds[EDS_MAX];
    size_t eds_len;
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

static void send_now(const struct can_frame *f)
{
    if (vsa_can_send(&S.can, f) < 0) S.tx_fail++;
}

/* Send what drive jj queued, through its link faults: silence drops all,
 * --drop/--delay act on TPDOs and heartbeats (the cyclic traffic), a lost
 * heartbeat (--hb-loss) drops heartbeats only. */
static void flush_drive(unsigned jj, double t)
{
    co_frame p;
    link_faults *L = &S.lf[jj];
    while (co_txq_pop(&S.q, &p)) {
        if (L->silence_after >= 0 && t >= L->silence_after) continue;
        co_kind k = co_classify(p.id, NULL, NULL);
        struct can_frame f;
        co_to_can(&p, &f);
        if (k == CO_KIND_HB && S.d[jj].hb_lost) continue;
        int cyclic = k == CO_KIND_TPDO || k == CO_KIND_HB;
        if (k == CO_KIND_TPDO) S.fb_sent++;
        if (k == CO_KIND_HB) S.hb_sent++;
        if (!cyclic || t < S.faults_after) { send_now(&f); continue; }
        if (L->drop > 0 && urand() < L->drop) { S.fb_dropped++; continue; }
        if (L->delay_s > 0) {
            if (S.dq_len == DQ) { S.dq_overflow++; continue; }
            delayed *d = &S.dq[(S.dq_head + S.dq_len++) % DQ];
            d->due = t + L->delay_s;
            d->f = f;
            S.fb_delayed++;
            continue;
        }
        send_now(&f);
    }
}

static void flush_delayed(double t)
{
    while (S.dq_len && S.dq[S.dq_head].due <= t) {
        send_now(&S.dq[S.dq_head].f);
        S.dq_head = (S.dq_head + 1) % DQ;
        S.dq_len--;
    }
}

static void integrate(double t0, double t1)
{
    while (t0 < t1) {
        double dt = t1 - t0 > 0.00025 ? 0.00025 : t1 - t0;
        double tm = t0 + dt;
        for (unsigned jj = 0; jj < NJ; ++jj) {
            if (!(S.present & (1u << jj))) continue;
            drive_step(&S.d[jj], tm, dt, &S.q);
            flush_drive(jj, tm);
        }
        t0 = tm;
    }
}

static void usage(FILE *o)
{
    fprintf(o,
"usage: vsafw --can SPEC [options] [fault injection]\n"
"Simulates the drives of the three VSA joints: one CANopen device per joint, two\n"
"CiA 402 axes each (primary motor, VSA motor) in cyclic synchronous position mode\n"
"(protocol: executor/protocol/PROTOCOL.md; object dictionary: vsa_drive.eds).\n"
"  --can SPEC            SocketCAN interface (vcan0) or user-space loopback loop:NAME\n"
"  --nodes A,B,C         node ids of joints 1..3 (default 1,2,3)\n"
"  --eds FILE            the drives' EDS (default: executor/protocol/vsa_drive.eds of this build)\n"
"  --duration S          exit after S seconds (default: run until SIGINT/SIGTERM)\n"
"  --init P1,..,P6       initial actuator positions, rad (phi1..3 axis 1, phi4..6 axis 2; default 0)\n"
"  --speed-limit V       speed limit of every actuator, rad/s (default 10)\n"
"  --pos-limit CH:MIN:MAX  position limits of channel CH (1..6), rad (default: none)\n"
"  --lag TAU             first-order lag time constant, s (default 0.005)\n"
"  --follow-limit E      default of the following error window 0x6065, rad (default 0.3;\n"
"                        the master's configuration replaces it)\n"
"  --seed N              random seed for --drop (default 1)\n"
"  --no-rt               do not ask for SCHED_FIFO (priority 70) and mlockall\n"
"fault injection (J = joint 1..3; without @J: all joints; T, S in s from start):\n"
"  --drop P[@J]          drop each TPDO/heartbeat frame with probability P\n"
"  --delay MS[@J]        delay TPDO/heartbeat frames by MS milliseconds\n"
"  --faults-after T      --drop and --delay start T seconds after start (default 0)\n"
"  --silence-after S[@J] the drive goes silent (sends nothing, ignores the bus) after S s\n"
"  --stuck CH[:T]        actuator channel CH (1..6) stops moving at T s (following error 0x8611)\n"
"  --fault-flag J[:T[:D]] joint J's drive reports an error (EMCY 0x5000 DEVICE_HARDWARE) at T s\n"
"                        (default 0) for D s (default: for good); FAULT until a fault reset\n"
"  --emcy J:T:CODE       as --fault-flag with the EMCY error code CODE (e.g. 0x4210), for good\n"
"  --fb-offset CH:T:OFF  from T s on, channel CH (1..6) reports its position OFF rad off\n"
"  --nmt-loss J:T        joint J's node leaves OPERATIONAL by itself at T s (to PRE-OPERATIONAL)\n"
"  --hb-loss J:T         joint J's node stops sending its heartbeat at T s (PDOs go on)\n"
"  --sdo-refuse J:INDEX:SUB:CODE  joint J's SDO server refuses writes to INDEX:SUB with abort CODE\n"
"  --joints LIST         simulate only these joints (e.g. 2 or 1,3); with a second vsafw on the\n"
"                        bus: a duplicated node\n"
"examples:\n"
"  vsafw --can vcan0\n"
"  vsafw --can loop:bus0 --duration 10 --init 0.1,0.2,0.3,0,0,0\n"
"  vsafw --can loop:bus0 --silence-after 2@3 --drop 0.05\n"
"  vsafw --can loop:bus0 --sdo-refuse 2:0x6060:0:0x06090030\n"
"On exit prints one line: 'vsafw: summary k=v ...' (see firmware_sim/README.md).\n"
"exit status: 0 normal end, 1 runtime error (CAN open/IO, EDS), 2 usage error\n");
}

static int parse_joint_suffix(char *arg, unsigned *mask)
{
    char *at = strchr(arg, '@');
    *mask = ALLJ;
    if (!at) return 0;
    *at = 0;
    char *e;
    long jn = strtol(at + 1, &e, 10);
    if (*e || jn < 1 || jn > 3) return -1;
    *mask = 1u << (jn - 1);
    return 0;
}

/* "J:T" or "J:T:X" with J 1..3. */
static int parse_joint_time(char *arg, unsigned *j, double *t, char **rest)
{
    char *c1 = strchr(arg, ':');
    if (!c1) return -1;
    *c1 = 0;
    char *c2 = strchr(c1 + 1, ':');
    if (c2) *c2 = 0;
    unsigned long jn;
    if (cli_ulong_c(arg, 3, &jn) || jn < 1 || cli_double(c1 + 1, t) || *t < 0) return -1;
    *j = (unsigned)jn - 1;
    if (rest) *rest = c2 ? c2 + 1 : NULL;
    else if (c2) return -1;
    return 0;
}

static int load_eds(const char *path, char *err, size_t errlen)
{
    char buf[PATH_MAX];
    if (!path) {
        /* next to this build: build/bin/vsafw -> executor/protocol/vsa_drive.eds */
        ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 64);
        if (n > 0) {
            buf[n] = 0;
            char *sl = strrchr(buf, '/');
            if (sl) { strcpy(sl, "/../../executor/protocol/vsa_drive.eds"); path = buf; }
        }
        if (!path || access(path, R_OK)) path = "executor/protocol/vsa_drive.eds";
    }
    FILE *f = fopen(path, "rb");
    if (!f) { snprintf(err, errlen, "cannot open EDS %.200s: %s (--eds FILE)", path, strerror(errno)); return -1; }
    S.eds_len = fread(S.eds, 1, sizeof S.eds, f);
    int big = !feof(f);
    fclose(f);
    if (big) { snprintf(err, errlen, "EDS %.200s is larger than %d bytes", path, EDS_MAX); return -1; }
    return 0;
}

static const char *short_state(uint8_t s)
{
    static const char *const n[] = {"NOT_READY", "SWITCH_ON_DISABLED", "READY_TO_SWITCH_ON", "SWITCHED_ON",
                                    "OPERATION_ENABLED", "QUICK_STOP_ACTIVE", "FAULT_REACTION_ACTIVE", "FAULT"};
    return s < 8 ? n[s] : "UNKNOWN";
}

int main(int argc, char **argv)
{
    const char *spec = NULL, *eds_path = NULL;
    double speed = 10.0, tau = 0.005, follow = 0.3;
    int rt = 1;
    double init[6] = {0}, duration = -1;
    unsigned nodes[NJ] = {1, 2, 3};
    S.rng = 1;
    S.present = ALLJ;
    struct { int ch; double lo, hi; } plim[6];
    int nplim = 0;
    struct { int ch; double t, off; } fboff[6];
    int nfboff = 0;
    struct { int ch; double t; } stuck[6];
    int nstuck = 0;
    drive_faults fi[NJ];
    for (unsigned jj = 0; jj < NJ; ++jj) {
        S.lf[jj].silence_after = -1;
        memset(&fi[jj], 0, sizeof fi[jj]);
        fi[jj].fault_at = fi[jj].fault_until = fi[jj].nmt_loss_at = fi[jj].hb_loss_at = -1;
    }
    enum { O_CAN = 1, O_DUR, O_INIT, O_SPEED, O_PLIM, O_LAG, O_FOLLOW, O_SEED, O_DROP, O_DELAY, O_SILENCE,
           O_STUCK, O_FAULT, O_FAFTER, O_NORT, O_FBOFF, O_JOINTS, O_NODES, O_EDS, O_EMCY, O_NMTLOSS, O_HBLOSS,
           O_SDOREF, O_HELP };
    static const struct option opts[] = {
        {"can", 1, 0, O_CAN}, {"duration", 1, 0, O_DUR}, {"init", 1, 0, O_INIT}, {"speed-limit", 1, 0, O_SPEED},
        {"pos-limit", 1, 0, O_PLIM}, {"lag", 1, 0, O_LAG}, {"follow-limit", 1, 0, O_FOLLOW}, {"seed", 1, 0, O_SEED},
        {"drop", 1, 0, O_DROP}, {"delay", 1, 0, O_DELAY}, {"silence-after", 1, 0, O_SILENCE},
        {"stuck", 1, 0, O_STUCK}, {"fault-flag", 1, 0, O_FAULT}, {"faults-after", 1, 0, O_FAFTER},
        {"no-rt", 0, 0, O_NORT}, {"fb-offset", 1, 0, O_FBOFF}, {"joints", 1, 0, O_JOINTS}, {"nodes", 1, 0, O_NODES},
        {"eds", 1, 0, O_EDS}, {"emcy", 1, 0, O_EMCY}, {"nmt-loss", 1, 0, O_NMTLOSS}, {"hb-loss", 1, 0, O_HBLOSS},
        {"sdo-refuse", 1, 0, O_SDOREF}, {"help", 0, 0, O_HELP}, {0, 0, 0, 0}};
    int o;
    while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        char buf[128];
        unsigned mask, j;
        double v, t;
        char *rest;
        unsigned long ul;
        if (optarg) snprintf(buf, sizeof buf, "%s", optarg);
        switch (o) {
        case O_CAN: spec = optarg; break;
        case O_EDS: eds_path = optarg; break;
        case O_DUR: if (cli_double(optarg, &duration) || duration < 0) goto bad; break;
        case O_INIT: if (cli_double_list(optarg, init, 6) != 6) goto bad; break;
        case O_SPEED: if (cli_double(optarg, &speed) || !(speed > 0)) goto bad; break;
        case O_PLIM: {
            int ch; double lo, hi; char tail;
            if (sscanf(optarg, "%d:%lf:%lf%c", &ch, &lo, &hi, &tail) != 3 || ch < 1 || ch > 6 || !(lo < hi)) goto bad;
            plim[nplim].ch = ch - 1; plim[nplim].lo = lo; plim[nplim].hi = hi;
            if (nplim < 5) nplim++;
            break;
        }
        case O_NORT: rt = 0; break;
        case O_FAFTER: if (cli_double(optarg, &S.faults_after) || S.faults_after < 0) goto bad; break;
        case O_LAG: if (cli_double(optarg, &tau) || !(tau > 0)) goto bad; break;
        case O_FOLLOW: if (cli_double(optarg, &follow) || !(follow > 0) || follow > 1000) goto bad; break;
        case O_SEED: if (cli_ulong_c(optarg, ULONG_MAX, &ul)) goto bad; S.rng = ul * 0x9E3779B97F4A7C15ULL + 1; break;
        case O_DROP: case O_DELAY: case O_SILENCE:
            if (parse_joint_suffix(buf, &mask) || cli_double(buf, &v) || v < 0) goto bad;
            if (o == O_DROP && v > 1) goto bad;
            for (unsigned jj = 0; jj < NJ; ++jj) {
                if (!(mask & (1u << jj))) continue;
                if (o == O_DROP) S.lf[jj].drop = v;
                else if (o == O_DELAY) S.lf[jj].delay_s = v / 1000.0;
                else S.lf[jj].silence_after = v;
            }
            break;
        case O_STUCK: case O_FAULT: {
            int n; t = 0;
            double dur = -1;
            char tail;
            int k = sscanf(optarg, "%d:%lf:%lf%c", &n, &t, &dur, &tail);
            if (k < 1 || k > 3 || t < 0 || (k == 3 && !(dur > 0))) goto bad;
            if (o == O_STUCK) {
                if (n < 1 || n > 6 || k == 3) goto bad;
                stuck[nstuck].ch = n - 1; stuck[nstuck].t = t;
                if (nstuck < 5) nstuck++;
            } else {
                if (n < 1 || n > 3) goto bad;
                fi[n - 1].fault_at = t;
                fi[n - 1].fault_until = k == 3 ? t + dur : -1;
                fi[n - 1].fault_code = 0x5000;
            }
            break;
        }
        case O_EMCY:
            if (parse_joint_time(buf, &j, &t, &rest) || !rest || cli_ulong_c(rest, 0xFFFF, &ul) || ul == 0) goto bad;
            fi[j].fault_at = t; fi[j].fault_until = -1; fi[j].fault_code = (uint16_t)ul;
            break;
        case O_NMTLOSS: case O_HBLOSS:
            if (parse_joint_time(buf, &j, &t, NULL)) goto bad;
            if (o == O_NMTLOSS) fi[j].nmt_loss_at = t; else fi[j].hb_loss_at = t;
            break;
        case O_SDOREF: {
            unsigned long jn, idx, sub, code;
            char *p1 = strtok(buf, ":"), *p2 = strtok(NULL, ":"), *p3 = strtok(NULL, ":"), *p4 = strtok(NULL, ":");
            if (!p4 || strtok(NULL, ":") || cli_ulong_c(p1, 3, &jn) || jn < 1 || cli_ulong_c(p2, 0xFFFF, &idx) ||
                cli_ulong_c(p3, 0xFF, &sub) || cli_ulong_c(p4, 0xFFFFFFFFul, &code) || code == 0)
                goto bad;
            fi[jn - 1].refuse_index = (uint16_t)idx; fi[jn - 1].refuse_sub = (uint8_t)sub;
            fi[jn - 1].refuse_code = (uint32_t)code;
            break;
        }
        case O_FBOFF: {
            int ch; double off; char tail;
            if (sscanf(optarg, "%d:%lf:%lf%c", &ch, &t, &off, &tail) != 3 || ch < 1 || ch > 6 || t < 0 || !(off == off))
                goto bad;
            fboff[nfboff].ch = ch - 1; fboff[nfboff].t = t; fboff[nfboff].off = off;
            if (nfboff < 5) nfboff++;
            break;
        }
        case O_JOINTS:
            S.present = 0;
            for (const char *q = optarg; *q; ++q) {
                if (*q >= '1' && *q <= '3' && (q[1] == ',' || q[1] == 0)) S.present |= 1u << (*q - '1');
                else if (*q != ',') goto bad;
            }
            if (!S.present) goto bad;
            break;
        case O_NODES: {
            char *s = buf;
            for (unsigned jj = 0; jj < NJ; ++jj) {
                char *e;
                long n = strtol(s, &e, 0);
                if (e == s || n < 1 || n > 127 || (jj < NJ - 1 && *e != ',') || (jj == NJ - 1 && *e)) goto bad;
                nodes[jj] = (unsigned)n;
                s = e + 1;
            }
            if (nodes[0] == nodes[1] || nodes[0] == nodes[2] || nodes[1] == nodes[2]) goto bad;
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
    for (int k = 0; k < nplim; ++k)
        if (init[plim[k].ch] < plim[k].lo || init[plim[k].ch] > plim[k].hi) {
            fprintf(stderr, "vsafw: --init outside --pos-limit\n");
            return 2;
        }
    char err[512];
    if (load_eds(eds_path, err, sizeof err)) { fprintf(stderr, "vsafw: %s\n", err); return 1; }
    for (unsigned jj = 0; jj < NJ; ++jj) {
        double in2[2] = {init[jj], init[jj + 3]};
        if (drive_init(&S.d[jj], (uint8_t)nodes[jj], S.eds, S.eds_len, in2, speed, tau, err, sizeof err)) {
            fprintf(stderr, "vsafw: %s\n", err);
            return 1;
        }
        S.d[jj].fi = fi[jj];
        for (unsigned a = 0; a < DRIVE_AXES; ++a) {
            co_od_entry *w = co_od_find(&S.d[jj].od, (uint16_t)(0x6065u + CO402_AXIS_OFFSET(a)), 0);
            if (w) w->value = w->dflt = (uint32_t)(follow * VSA_COUNTS_PER_RAD + 0.5);
        }
    }
    for (int k = 0; k < nplim; ++k) {
        actuator *A = &S.d[plim[k].ch % NJ].act[plim[k].ch / NJ];
        A->pmin = plim[k].lo; A->pmax = plim[k].hi;
    }
    for (int k = 0; k < nstuck; ++k) S.d[stuck[k].ch % NJ].act[stuck[k].ch / NJ].stuck_at = stuck[k].t;
    for (int k = 0; k < nfboff; ++k) {
        actuator *A = &S.d[fboff[k].ch % NJ].act[fboff[k].ch / NJ];
        A->fb_offset_at = fboff[k].t; A->fb_offset = fboff[k].off;
    }
    for (unsigned jj = 0; jj < NJ; ++jj)
        if (!(S.present & (1u << jj))) S.lf[jj].silence_after = 0;   /* absent: silent from the start */
    co_txq_init(&S.q);
    /* a drive hears everything (NMT, SYNC, its PDOs and SDOs, the master's heartbeat) */
    int rc = vsa_can_open(&S.can, spec, NULL, 0, 0, err, sizeof err);
    if (rc < 0) { fprintf(stderr, "vsafw: %s\n", err); return 1; }
    signal(SIGINT, on_sig);
    signal(SIGTERM, on_sig);
    if (rt) {
        struct sched_param sp = {.sched_priority = 70};
        int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
        if (e) fprintf(stderr, "vsafw: note: SCHED_FIFO not permitted (%s): normal scheduling (--no-rt to silence)\n", strerror(e));
        else if (mlockall(MCL_CURRENT | MCL_FUTURE)) fprintf(stderr, "vsafw: note: mlockall: %s\n", strerror(errno));
    }

    double t0 = now_s(), last = 0;
    while (!stop_flag) {
        double t = now_s() - t0;
        if (duration >= 0 && t >= duration) break;
        integrate(last, t);
        last = t;
        flush_delayed(t);
        struct pollfd pfd = {S.can.fd, POLLIN, 0};
        int pr = poll(&pfd, 1, 1);
        if (pr < 0 && errno != EINTR) { perror("vsafw: poll"); return 1; }
        struct can_frame f;
        while ((rc = vsa_can_recv(&S.can, &f)) == 1) {
            double tr = now_s() - t0;
            integrate(last, tr);
            last = tr;
            co_frame p;
            if (co_from_can(&f, &p)) { S.rx_other++; continue; }
            S.rx++;
            for (unsigned jj = 0; jj < NJ; ++jj) {
                if (!(S.present & (1u << jj))) continue;
                if (S.lf[jj].silence_after >= 0 && tr >= S.lf[jj].silence_after) continue;   /* a dead drive */
                drive_on_frame(&S.d[jj], &p, tr, &S.q);
                flush_drive(jj, tr);
            }
        }
        if (rc < 0) { fprintf(stderr, "vsafw: recv: %s\n", strerror(-rc)); return 1; }
    }
    double t = now_s() - t0;
    unsigned long long syncs = 0, rpdos = 0, trans = 0, stale = 0, sdo = 0;
    for (unsigned jj = 0; jj < NJ; ++jj) {
        syncs = S.d[jj].dev.syncs > syncs ? S.d[jj].dev.syncs : syncs;
        rpdos += S.d[jj].dev.rpdos;
        trans += S.d[jj].transitions;
        stale += S.d[jj].stale_syncs;
        sdo += S.d[jj].dev.sdo.requests;
    }
    printf("vsafw: summary duration_s=%.3f syncs=%llu rpdos=%llu stale_syncs=%llu tpdos=%llu fb_dropped=%llu "
           "fb_delayed=%llu hb_sent=%llu sdo_requests=%llu rx=%llu rx_other=%llu tx_fail=%llu transitions=%llu",
           t, syncs, rpdos, stale, S.fb_sent, S.fb_dropped, S.fb_delayed, S.hb_sent, sdo, S.rx, S.rx_other,
           S.tx_fail, trans);
    /* on a loop bus the slot names this node in a sender's per-peer losses (vsaexec's peer_lost_slots) */
    if (!strncmp(S.can.spec, "loop:", 5)) printf(" slot=%d", S.can.slot);
    const char *sep = " nmt=";
    for (unsigned jj = 0; jj < NJ; ++jj, sep = ",") printf("%s%s", sep, co_nmt_state_name(S.d[jj].dev.nmt));
    sep = " states=";
    for (unsigned jj = 0; jj < NJ; ++jj, sep = ",") printf("%s%s", sep, short_state(S.d[jj].fsa[0].state));
    sep = " states2=";
    for (unsigned jj = 0; jj < NJ; ++jj, sep = ",") printf("%s%s", sep, short_state(S.d[jj].fsa[1].state));
    sep = " errors=";
    for (unsigned jj = 0; jj < NJ; ++jj, sep = ",") printf("%s0x%04x", sep, drive_error(&S.d[jj]));
    sep = " pos=";
    for (unsigned c = 0; c < 6; ++c, sep = ",") printf("%s%.6f", sep, S.d[c % NJ].act[c / NJ].x);
    printf("\n");
    vsa_can_close(&S.can);
    return 0;
}
