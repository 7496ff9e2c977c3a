/*
 * wake_probe -- the loop bench's witness of a CPU (tests/runtime/bench_loop.py).
 *
 * A periodic real-time thread as cyclictest runs one (SCHED_FIFO, pinned, memory
 * locked, an absolute CLOCK_MONOTONIC schedule that skips the periods a late
 * wake-up missed), which records the due and wake-up time of every sample, in
 * CLOCK_MONOTONIC ns, the clock vsaexec's --timing-log uses. cyclictest prints
 * only cycle numbers and latencies, and its samples' times can only be
 * reconstructed from them; explaining one late wake-up of vsaexec needs to know
 * whether a sample due during it was held up too.
 *
 *   wake_probe --cpu N --prio P --interval-us I --duration S
 *
 * Output on stdout at exit, CSV: due_ns,wake_ns (one row per sample). Storage is
 * static (S x 1e6 / I samples at most, bounded by PROBE_MAX); nothing is written
 * while running. Exit status 0, or 1 with a message when the real-time setup
 * (priority, affinity, mlockall) fails: a probe that is not real-time witnesses
 * nothing.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#define PROBE_MAX 400000u       /* samples: 400 s at 1 kHz (6.4 MB, locked) */

static int64_t g_due[PROBE_MAX], g_wake[PROBE_MAX];

static int64_t now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static int usage(const char *why)
{
    fprintf(stderr, "wake_probe: %s\nusage: wake_probe --cpu N --prio P --interval-us I --duration S\n", why);
    return 2;
}

int main(int argc, char **argv)
{
    long cpu = -1, prio = 0, interval_us = 1000;
    double duration = 0;
    for (int i = 1; i + 1 < argc; i += 2) {
        char *end = NULL;
        if (!strcmp(argv[i], "--cpu")) cpu = strtol(argv[i + 1], &end, 10);
        else if (!strcmp(argv[i], "--prio")) prio = strtol(argv[i + 1], &end, 10);
        else if (!strcmp(argv[i], "--interval-us")) interval_us = strtol(argv[i + 1], &end, 10);
        else if (!strcmp(argv[i], "--duration")) duration = strtod(argv[i + 1], &end);
        else return usage("unknown option");
        if (!end || *end) return usage("not a number");
    }
    if (argc % 2 == 0 || cpu < 0 || prio < 1 || prio > 99 || interval_us < 50 || duration <= 0)
        return usage("--cpu, --prio 1..99, --interval-us >= 50 and --duration > 0 are needed");
    uint64_t n_max = (uint64_t)(duration * 1e6 / (double)interval_us) + 1;
    if (n_max > PROBE_MAX) return usage("more samples than the probe stores");

    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET((int)cpu, &set);
    struct sched_param sp = {.sched_priority = (int)prio};
    if (sched_setaffinity(0, sizeof set, &set) || sched_setscheduler(0, SCHED_FIFO, &sp) ||
        mlockall(MCL_CURRENT | MCL_FUTURE)) {
        fprintf(stderr, "wake_probe: real-time setup: %s\n", strerror(errno));
        return 1;
    }
    const int64_t iv = interval_us * 1000;
    int64_t due = now_ns() + iv, end = due + (int64_t)(duration * 1e9);
    uint64_t n = 0;
    while (due < end && n < n_max) {
        struct timespec d = {(time_t)(due / 1000000000), (long)(due % 1000000000)};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &d, NULL) == EINTR) {}
        int64_t w = now_ns();
        g_due[n] = due;
        g_wake[n] = w;
        ++n;
        /* as cyclictest: the next period still ahead, the missed ones skipped */
        do due += iv; while (due <= w);
    }
    printf("due_ns,wake_ns\n");
    for (uint64_t i = 0; i < n; ++i) printf("%lld,%lld\n", (long long)g_due[i], (long long)g_wake[i]);
    return 0;
}
