/*
 * rtctl -- LCM test client for the runtime tests (tests/runtime/test_runtime_lcm.py).
 *   rtctl [--lcm URL] [--name NAME] [--timeout S] state
 *   rtctl [...] wait [--mode M] [--cycle-ge N] [--fault] [--swaps-ge N]
 *   rtctl [...] send CMD [VALUE [ARG]] [--run-id ID] [--target T]
 *   rtctl [...] garbage                       (undecodable bytes on NAME.control)
 * CMD: start stop hold resume period stop_now swap fault_reset, or a number.
 * Prints "state k=v ..." or "reply command=C accepted=A reason=R".
 * Exit: 0 condition met / accepted; 1 rejected; 3 timeout; 2 usage.
 */
#include <lcm/lcm.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "vsa_control_reply_t.h"
#include "vsa_control_t.h"
#include "vsa_exec_state_t.h"

static const char *MODES[] = {"INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN", "STOPPING", "STOPPED", "HOLD", "FAULT"};
static vsa_exec_state_t *g_state;
static int g_reply = 0, g_reply_cmd, g_reply_ok;
static char g_reason[256];

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void on_state(const lcm_recv_buf_t *rb, const char *ch, const vsa_exec_state_t *m, void *u)
{
    (void)rb; (void)ch; (void)u;
    if (g_state) vsa_exec_state_t_destroy(g_state);
    g_state = vsa_exec_state_t_copy(m);
}

static void on_reply(const lcm_recv_buf_t *rb, const char *ch, const vsa_control_reply_t *m, void *u)
{
    (void)rb; (void)ch; (void)u;
    g_reply = 1;
    g_reply_cmd = m->command;
    g_reply_ok = m->accepted;
    snprintf(g_reason, sizeof g_reason, "%s", m->reason);
}

static void print_state(const vsa_exec_state_t *s)
{
    printf("state tick=%lld mode=%s phase=%.6f cycle=%lld period_s=%.6f period_target_s=%.6f fault_bits=0x%x "
           "overruns=%lld ctrl_accepted=%lld ctrl_rejected=%lld table_crc=0x%08x table_swaps=%lld "
           "table_swaps_refused=%lld can_rx_stale=%lld can_rx_foreign=%lld can_err_frames=%lld run_id=%lld "
           "max_abs_track_err=%.6g last_event=\"%s\"\n",
           (long long)s->tick, (s->mode >= 0 && s->mode < 9) ? MODES[s->mode] : "?", s->phase, (long long)s->cycle,
           s->period_s, s->period_target_s, (unsigned)s->fault_bits, (long long)s->overruns,
           (long long)s->ctrl_accepted, (long long)s->ctrl_rejected, (unsigned)s->table_crc,
           (long long)s->table_swaps, (long long)s->table_swaps_refused, (long long)s->can_rx_stale,
           (long long)s->can_rx_foreign, (long long)s->can_err_frames, (long long)s->run_id,
           s->max_abs_track_err, s->last_event);
}

int main(int argc, char **argv)
{
    const char *url = "udpm://239.255.76.67:7667?ttl=0", *name = "vsa0", *target = NULL;
    double timeout = 10;
    int i = 1;
    for (; i < argc && !strncmp(argv[i], "--", 2); i += 2) {
        if (i + 1 >= argc) return 2;
        if (!strcmp(argv[i], "--lcm")) url = argv[i + 1];
        else if (!strcmp(argv[i], "--name")) name = argv[i + 1];
        else if (!strcmp(argv[i], "--timeout")) timeout = atof(argv[i + 1]);
        else return 2;
    }
    if (i >= argc) { fprintf(stderr, "usage: see rtctl.c\n"); return 2; }
    const char *verb = argv[i++];
    lcm_t *l = lcm_create(url);
    if (!l) { fprintf(stderr, "rtctl: lcm_create failed\n"); return 2; }
    char ch[128];
    snprintf(ch, sizeof ch, "%s.state", name);
    vsa_exec_state_t_subscribe(l, ch, on_state, NULL);
    snprintf(ch, sizeof ch, "%s.control_reply", name);
    vsa_control_reply_t_subscribe(l, ch, on_reply, NULL);
    double t_end = now() + timeout;
    while (!g_state && now() < t_end) lcm_handle_timeout(l, 50);
    if (!g_state) { printf("timeout: no state\n"); return 3; }
    if (!strcmp(verb, "state")) { print_state(g_state); return 0; }
    if (!strcmp(verb, "wait")) {
        int mode = -1, fault = 0;
        long long cyc = -1, swaps = -1;
        for (; i < argc; ++i) {
            if (!strcmp(argv[i], "--mode") && i + 1 < argc) {
                ++i;
                for (int m = 0; m < 9; ++m) if (!strcmp(argv[i], MODES[m])) mode = m;
                if (mode < 0) return 2;
            } else if (!strcmp(argv[i], "--cycle-ge") && i + 1 < argc) cyc = atoll(argv[++i]);
            else if (!strcmp(argv[i], "--swaps-ge") && i + 1 < argc) swaps = atoll(argv[++i]);
            else if (!strcmp(argv[i], "--fault")) fault = 1;
            else return 2;
        }
        while (now() < t_end) {
            vsa_exec_state_t *s = g_state;
            if ((mode < 0 || s->mode == mode) && (cyc < 0 || s->cycle >= cyc) && (!fault || s->fault_bits) &&
                (swaps < 0 || s->table_swaps >= swaps)) {
                print_state(s);
                return 0;
            }
            lcm_handle_timeout(l, 20);
        }
        print_state(g_state);
        printf("timeout: condition not met\n");
        return 3;
    }
    vsa_control_t m;
    memset(&m, 0, sizeof m);
    m.target = (char *)(target ? target : name);
    m.run_id = g_state->run_id;
    m.arg = "";
    snprintf(ch, sizeof ch, "%s.control", name);
    if (!strcmp(verb, "garbage")) {
        unsigned char junk[7] = {1, 2, 3, 4, 5, 6, 7};
        lcm_publish(l, ch, junk, sizeof junk);
    } else if (!strcmp(verb, "send")) {
        if (i >= argc) return 2;
        const char *c = argv[i++];
        static const char *names[] = {"", "start", "stop", "hold", "resume", "period", "stop_now", "swap", "fault_reset"};
        int code = -1000;
        for (int k = 1; k < (int)(sizeof names / sizeof names[0]); ++k) if (!strcmp(c, names[k])) code = k;
        if (code == -1000) code = atoi(c);
        m.command = (int8_t)code;
        if (i < argc && strncmp(argv[i], "--", 2)) m.value = strtod(argv[i++], NULL);
        if (i < argc && strncmp(argv[i], "--", 2)) m.arg = argv[i++];
        for (; i + 1 < argc; i += 2) {
            if (!strcmp(argv[i], "--run-id")) m.run_id = atoll(argv[i + 1]);
            else if (!strcmp(argv[i], "--target")) m.target = argv[i + 1];
            else return 2;
        }
        vsa_control_t_publish(l, ch, &m);
    } else {
        return 2;
    }
    while (!g_reply && now() < t_end) lcm_handle_timeout(l, 20);
    if (!g_reply) { printf("timeout: no reply\n"); return 3; }
    printf("reply command=%d accepted=%d reason=%s\n", g_reply_cmd, g_reply_ok, g_reason);
    return g_reply_ok ? 0 : 1;
}
