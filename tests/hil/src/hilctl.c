/*
 * hilctl: the HIL scenarios' LCM hand on the executor (tests/hil/README.md).
 *
 * Talks to one running vsaexec over LCM with the project's types (lcmtypes/):
 * reads its state on "<name>.state", sends vsa.control_t on "<name>.control"
 * with the run_id the executor publishes (lcmtypes/control_t.lcm) and waits for
 * its vsa.control_reply_t on "<name>.control_reply".
 *
 * Usage:
 *   hilctl [--lcm URL] [--name NAME] [--timeout S] state
 *   hilctl [...] wait [--mode M] [--cycle-ge N] [--cycles-more K] [--run-states N] [--tick-ge N]
 *                     [--fault | --no-fault]
 *   hilctl [...] send CMD [VALUE [ARG]] [--run-id ID] [--target T]
 *     CMD: start stop hold resume period stop_now swap fault_reset, or a number (-128..127)
 * Examples:
 *   hilctl --name vsa wait --mode RUN --cycle-ge 2
 *   hilctl --name vsa send period 1.5
 *   hilctl --name vsa send swap 0 /hil/in/b.bin
 *   hilctl --name vsa send hold --run-id 1      # a stale run id: must be rejected
 *
 * Prints the state it saw ("state tick=... mode=RUN ...") or the reply
 * ("reply command=5 accepted=1 reason=ok"). wait --cycles-more K: K cycles
 * more than the first state seen; --run-states N: also N states in RUN with
 * cycle >= 1 seen during the wait (on a loaded host the executor's LCM thread
 * publishes fewer: the run goes on until it has them, at most --timeout, and
 * prints how many and how much longer it took); --no-fault: the condition also needs
 * fault_bits 0, and a state with a fault ends the wait at once (exit 4).
 * Exit status: 0 when the wait condition held or the command was accepted; 1
 * when the command was rejected; 3 on timeout (no state, condition not met, or
 * no reply); 4 when a wait --no-fault saw a fault; 2 on usage errors or when
 * LCM cannot be opened.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <time.h>

#include <lcm/lcm.h>

#include "vsa_control_reply_t.h"
#include "vsa_control_t.h"
#include "vsa_exec_state_t.h"

/* exec_state_t MODE_* in order of their codes */
static const char *const MODE_NAMES[] = { "INIT", "WAIT_FEEDBACK", "READY", "RAMP_IN", "RUN",
                                          "STOPPING", "STOPPED", "HOLD", "FAULT", "QUICK_STOP" };
/* exec_state_t STOP_* */
static const char *const STOP_NAMES[] = { "NONE", "NORMAL", "QUICK", "FREEZE" };
#define N_MODES ((int)(sizeof MODE_NAMES / sizeof MODE_NAMES[0]))

static const struct { const char *name; int code; } COMMANDS[] = {
    { "start", VSA_CONTROL_T_CMD_START },   { "stop", VSA_CONTROL_T_CMD_STOP },
    { "hold", VSA_CONTROL_T_CMD_HOLD },     { "resume", VSA_CONTROL_T_CMD_RESUME },
    { "period", VSA_CONTROL_T_CMD_PERIOD }, { "stop_now", VSA_CONTROL_T_CMD_STOP_NOW },
    { "swap", VSA_CONTROL_T_CMD_SWAP_TABLE }, { "fault_reset", VSA_CONTROL_T_CMD_FAULT_RESET },
};

typedef struct {
    int have_state;
    vsa_exec_state_t *state; /* latest, owned (vsa_exec_state_t_copy) */
    long long run_states;    /* states in RUN with cycle >= 1 seen (--run-states) */
    int have_reply;
    int reply_command;
    int reply_accepted;
    char reply_reason[256];
    long long min_reply_utime;
} ctx_t;

static long long now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (long long)ts.tv_sec * 1000000LL + ts.tv_nsec / 1000;
}

static double mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static const char *mode_name(int m)
{
    return (m >= 0 && m < N_MODES) ? MODE_NAMES[m] : "?";
}

static const char *stop_name(int k)
{
    return (k >= 0 && k < (int)(sizeof STOP_NAMES / sizeof STOP_NAMES[0])) ? STOP_NAMES[k] : "?";
}

static void on_state(const lcm_recv_buf_t *rbuf, const char *channel, const vsa_exec_state_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    ctx_t *c = user;
    if (c->state)
        vsa_exec_state_t_destroy(c->state);
    c->state = vsa_exec_state_t_copy(msg);
    c->have_state = 1;
    if (msg->mode == VSA_EXEC_STATE_T_MODE_RUN && msg->cycle >= 1)
        c->run_states++;
}

static void on_reply(const lcm_recv_buf_t *rbuf, const char *channel, const vsa_control_reply_t *msg, void *user)
{
    (void)rbuf;
    (void)channel;
    ctx_t *c = user;
    if (msg->utime < c->min_reply_utime)
        return;
    c->have_reply = 1;
    c->reply_command = msg->command;
    c->reply_accepted = msg->accepted ? 1 : 0;
    snprintf(c->reply_reason, sizeof c->reply_reason, "%s", msg->reason ? msg->reason : "");
}

static void print_state(const vsa_exec_state_t *s)
{
    printf("state tick=%lld mode=%s stop=%s cycle=%lld phase=%.6f period=%.6f period_target=%.6f "
           "fault_bits=0x%x max_abs_track_err=%.6g overruns=%lld slipped_ticks=%lld can_tx=%lld can_rx=%lld "
           "ctrl_accepted=%lld ctrl_rejected=%lld table_crc=0x%08x table_swaps=%lld "
           "table_swaps_refused=%lld run_id=%lld last_event=\"%s\"\n",
           (long long)s->tick, mode_name(s->mode), stop_name(s->stop_kind), (long long)s->cycle, s->phase, s->period_s,
           s->period_target_s, (unsigned)s->fault_bits, s->max_abs_track_err, (long long)s->overruns,
           (long long)s->slipped_ticks,
           (long long)s->can_tx, (long long)s->can_rx, (long long)s->ctrl_accepted,
           (long long)s->ctrl_rejected, (unsigned)s->table_crc, (long long)s->table_swaps,
           (long long)s->table_swaps_refused, (long long)s->run_id, s->last_event ? s->last_event : "");
    fflush(stdout);
}

/* Handles LCM until pred(c) holds or the deadline passes; returns 1 if it held. */
static int pump(lcm_t *lcm, ctx_t *c, double deadline, int (*pred)(const ctx_t *, const void *), const void *arg)
{
    while (!pred(c, arg)) {
        double left = deadline - mono_s();
        if (left <= 0)
            return 0;
        int ms = left > 0.1 ? 100 : (int)(left * 1000) + 1;
        if (lcm_handle_timeout(lcm, ms) < 0) {
            fprintf(stderr, "hilctl: lcm_handle_timeout failed\n");
            return 0;
        }
    }
    return 1;
}

static int pred_state(const ctx_t *c, const void *arg)
{
    (void)arg;
    return c->have_state;
}

static int pred_reply(const ctx_t *c, const void *arg)
{
    (void)arg;
    return c->have_reply;
}

typedef struct {
    int mode;          /* -1: any */
    long long cycle_ge; /* -1: any */
    long long tick_ge;  /* -1: any */
    int fault;         /* 1: fault_bits != 0; -1: fault_bits == 0, and a fault ends the wait */
    long long cycles_more; /* -1: any; else cycle_ge = the first state's cycle + this */
    long long run_states;  /* -1: any; else this many RUN states with cycle >= 1 seen */
    int settled;           /* 1: the period has reached its target (the start slew or a change is over) */
    double others_met;     /* when the other conditions first held (mono_s), 0: not yet */
} wait_cond;

static int pred_wait(const ctx_t *c, const void *arg)
{
    wait_cond *w = (wait_cond *)arg;
    if (!c->have_state)
        return 0;
    const vsa_exec_state_t *s = c->state;
    if (w->cycles_more >= 0) {
        w->cycle_ge = s->cycle + w->cycles_more;
        w->cycles_more = -1;
    }
    if (w->fault < 0 && s->fault_bits != 0)
        return 1; /* ends the wait: the caller tells it from success */
    if (w->mode >= 0 && s->mode != w->mode)
        return 0;
    if (w->cycle_ge >= 0 && s->cycle < w->cycle_ge)
        return 0;
    if (w->tick_ge >= 0 && s->tick < w->tick_ge)
        return 0;
    if (w->fault > 0 && s->fault_bits == 0)
        return 0;
    if (w->settled && fabs(s->period_s - s->period_target_s) > 1e-6)
        return 0;
    if (w->run_states >= 0) {
        if (w->others_met == 0)
            w->others_met = mono_s();
        if (c->run_states < w->run_states)
            return 0;
    }
    return 1;
}

static int usage(void)
{
    fprintf(stderr,
            "usage: hilctl [--lcm URL] [--name NAME] [--timeout S] state\n"
            "       hilctl [...] wait [--mode M] [--cycle-ge N] [--cycles-more K] [--run-states N] [--tick-ge N]\n"
            "                         [--settled] [--fault | --no-fault]\n"
            "  --settled: the period has reached its target (the start slew or a period change is over)\n"
            "       hilctl [...] send CMD [VALUE [ARG]] [--run-id ID] [--target T]\n"
            "  CMD: start stop hold resume period stop_now swap fault_reset, or a number\n"
            "examples:\n"
            "  hilctl --name vsa wait --mode RUN --cycle-ge 2\n"
            "  hilctl --name vsa send period 1.5\n"
            "  hilctl --name vsa send swap 0 /hil/in/b.bin\n");
    return 2;
}

int main(int argc, char **argv)
{
    const char *url = NULL, *name = "vsa";
    double timeout = 10.0;
    int i = 1;
    for (; i < argc && strncmp(argv[i], "--", 2) == 0; i += 2) {
        if (i + 1 >= argc)
            return usage();
        if (!strcmp(argv[i], "--lcm"))
            url = argv[i + 1];
        else if (!strcmp(argv[i], "--name"))
            name = argv[i + 1];
        else if (!strcmp(argv[i], "--timeout"))
            timeout = atof(argv[i + 1]);
        else
            return usage();
    }
    if (i >= argc)
        return usage();
    const char *verb = argv[i++];

    lcm_t *lcm = lcm_create(url);
    if (!lcm) {
        fprintf(stderr, "hilctl: lcm_create(%s) failed\n", url ? url : "default");
        return 2;
    }
    ctx_t c;
    memset(&c, 0, sizeof c);
    char ch_state[256], ch_control[256], ch_reply[256];
    snprintf(ch_state, sizeof ch_state, "%s.state", name);
    snprintf(ch_control, sizeof ch_control, "%s.control", name);
    snprintf(ch_reply, sizeof ch_reply, "%s.control_reply", name);
    vsa_exec_state_t_subscribe(lcm, ch_state, on_state, &c);
    vsa_control_reply_t_subscribe(lcm, ch_reply, on_reply, &c);
    double deadline = mono_s() + timeout;

    if (!strcmp(verb, "state")) {
        if (!pump(lcm, &c, deadline, pred_state, NULL)) {
            fprintf(stderr, "hilctl: no state on %s within %.1f s\n", ch_state, timeout);
            return 3;
        }
        print_state(c.state);
        return 0;
    }

    if (!strcmp(verb, "wait")) {
        wait_cond w = { -1, -1, -1, 0, -1, -1, 0, 0 };
        double t_wait = mono_s();
        for (; i < argc; ++i) {
            if (!strcmp(argv[i], "--fault")) {
                w.fault = 1;
            } else if (!strcmp(argv[i], "--no-fault")) {
                w.fault = -1;
            } else if (!strcmp(argv[i], "--settled")) {
                w.settled = 1;
            } else if (i + 1 < argc && !strcmp(argv[i], "--cycles-more")) {
                w.cycles_more = atoll(argv[++i]);
            } else if (i + 1 < argc && !strcmp(argv[i], "--run-states")) {
                w.run_states = atoll(argv[++i]);
            } else if (i + 1 < argc && !strcmp(argv[i], "--mode")) {
                ++i;
                for (int m = 0; m < N_MODES; ++m)
                    if (!strcasecmp(argv[i], MODE_NAMES[m]))
                        w.mode = m;
                if (w.mode < 0)
                    return usage();
            } else if (i + 1 < argc && !strcmp(argv[i], "--cycle-ge")) {
                w.cycle_ge = atoll(argv[++i]);
            } else if (i + 1 < argc && !strcmp(argv[i], "--tick-ge")) {
                w.tick_ge = atoll(argv[++i]);
            } else {
                return usage();
            }
        }
        int ok = pump(lcm, &c, deadline, pred_wait, &w);
        if (w.run_states >= 0)
            printf("run_states: %lld RUN states (cycle >= 1) in %.2f s, %.2f s after the other conditions held%s\n",
                   c.run_states, mono_s() - t_wait, w.others_met > 0 ? mono_s() - w.others_met : 0.0,
                   w.others_met > 0 && mono_s() - w.others_met > 0.05 ? " (the run went on for them)" : "");
        if (c.have_state)
            print_state(c.state);
        if (!ok) {
            fprintf(stderr, "hilctl: wait condition not met within %.1f s\n", timeout);
            return 3;
        }
        if (w.fault < 0 && c.state->fault_bits != 0) {
            fprintf(stderr, "hilctl: a fault (fault_bits 0x%x) ends the wait\n", (unsigned)c.state->fault_bits);
            return 4;
        }
        return 0;
    }

    if (!strcmp(verb, "send")) {
        if (i >= argc)
            return usage();
        const char *cmd = argv[i++];
        int code = -1000;
        for (size_t k = 0; k < sizeof COMMANDS / sizeof COMMANDS[0]; ++k)
            if (!strcmp(cmd, COMMANDS[k].name))
                code = COMMANDS[k].code;
        if (code == -1000) {
            char *end;
            long v = strtol(cmd, &end, 0);
            if (*end || v < -128 || v > 127)
                return usage();
            code = (int)v;
        }
        double value = 0.0;
        const char *arg = "";
        const char *target = name;
        long long run_id = 0;
        int have_run_id = 0, npos = 0;
        for (; i < argc; ++i) {
            if (i + 1 < argc && !strcmp(argv[i], "--run-id")) {
                run_id = atoll(argv[++i]);
                have_run_id = 1;
            } else if (i + 1 < argc && !strcmp(argv[i], "--target")) {
                target = argv[++i];
            } else if (npos == 0) {
                value = strtod(argv[i], NULL);
                ++npos;
            } else if (npos == 1) {
                arg = argv[i];
                ++npos;
            } else {
                return usage();
            }
        }
        if (!have_run_id) {
            if (!pump(lcm, &c, deadline, pred_state, NULL)) {
                fprintf(stderr, "hilctl: no state on %s within %.1f s (need its run_id)\n", ch_state, timeout);
                return 3;
            }
            run_id = c.state->run_id;
        }
        vsa_control_t m;
        memset(&m, 0, sizeof m);
        m.utime = now_us();
        m.target = (char *)target;
        m.run_id = run_id;
        m.command = (int8_t)code;
        m.value = value;
        m.arg = (char *)arg;
        c.min_reply_utime = 0;
        c.have_reply = 0;
        if (vsa_control_t_publish(lcm, ch_control, &m) != 0) {
            fprintf(stderr, "hilctl: publish on %s failed\n", ch_control);
            return 2;
        }
        if (!pump(lcm, &c, deadline, pred_reply, NULL)) {
            fprintf(stderr, "hilctl: no reply on %s within %.1f s\n", ch_reply, timeout);
            return 3;
        }
        printf("reply command=%d accepted=%d reason=\"%s\"\n", c.reply_command, c.reply_accepted, c.reply_reason);
        fflush(stdout);
        return c.reply_accepted ? 0 : 1;
    }
    return usage();
}
