/*
 * stats.h -- vsaexec's loop timing statistics (wake-up lateness and period
 * error histograms at 1 us resolution), the state snapshot it publishes for LCM
 * each tick, and the summary line printed at exit (README.md, "The tools").
 */
#ifndef VSAEXEC_STATS_H
#define VSAEXEC_STATS_H

#include <stdint.h>
#include <stdio.h>

#include "../core/vsa_exec.h"

#define VX_HIST_US 20000

/* One overrun (a wake-up a whole tick or more late), for explaining it afterwards
 * (tests/runtime/bench_loop.py matches it against cyclictest run alongside). */
typedef struct {
    int64_t wake_ns;             /* CLOCK_MONOTONIC of the late wake-up */
    int32_t late_us;             /* how late */
    int32_t prev_work_us;        /* how long the tick before it worked (wake-up to sleep) */
    uint32_t missed;             /* whole ticks missed */
} vx_overrun_rec;
#define VX_OVERRUN_LOG 4096

typedef struct {
    uint32_t late_hist[VX_HIST_US + 1], perr_hist[VX_HIST_US + 1];
    uint64_t late_n, perr_n;
    int64_t late_max_ns, perr_max_ns;
    uint64_t overruns;           /* ticks missed */
    vx_overrun_rec overrun_log[VX_OVERRUN_LOG]; /* the first VX_OVERRUN_LOG overruns */
    uint32_t overrun_events;     /* late wake-ups (each may miss several ticks) */
    int64_t work_max_ns;         /* longest tick (wake-up to sleep) */
} vx_stats;

/* Count one sample |v_ns| into a histogram (the last bin takes everything beyond). */
void vx_hist_add(uint32_t *h, uint64_t *n, int64_t *max_ns, int64_t v_ns);
/* The p-quantile (0..1) of a histogram in us; 0 when empty. */
double vx_hist_pct(const uint32_t *h, uint64_t n, double p);

/* Record one late wake-up (constant time, no allocation; beyond the log's size only counted). */
void vx_stats_overrun(vx_stats *st, int64_t wake_ns, int64_t late_ns, int64_t prev_work_ns, uint64_t missed);
/* Write the overrun log as CSV (wake_ns,late_us,prev_work_us,missed) to path. Returns 0 or -1 (errno). */
int vx_stats_write_overruns(const vx_stats *st, const char *path);

/* The phase u in [0,1) of a core output, as a double (host only). */
static inline double vx_phase_u(const vsa_exec_output *o) { return (double)o->phase_q * 0x1p-64; }

struct vsaexec;
/* Fill the back buffer of x->snap from the loop's state and publish it. */
void vx_snapshot(struct vsaexec *x);
/* Print the one-line summary 'vsaexec: summary key=value ...' on f. */
void vx_print_summary(const struct vsaexec *x, FILE *f, int exit_code, const char *end_reason,
                      uint64_t bridge_rejected, uint64_t bridge_swaps_refused, int use_lcm);

#endif
