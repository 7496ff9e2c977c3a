/*
 * stats.h -- vsaexec's loop timing statistics (wake-up lateness and period
 * error histograms at 1 us resolution), the state snapshot it publishes for LCM
 * each tick, and the summary line printed at exit (README.md, "The tools").
 */
#ifndef VSAEXEC_STATS_H
#define VSAEXEC_STATS_H

#include <stdint.h>
#include <stdio.h>

#define VX_HIST_US 20000

typedef struct {
    uint32_t late_hist[VX_HIST_US + 1], perr_hist[VX_HIST_US + 1];
    uint64_t late_n, perr_n;
    int64_t late_max_ns, perr_max_ns;
    uint64_t overruns;           /* ticks missed */
    uint64_t rebases;            /* schedule re-based after a long stall */
} vx_stats;

/* Count one sample |v_ns| into a histogram (the last bin takes everything beyond). */
void vx_hist_add(uint32_t *h, uint64_t *n, int64_t *max_ns, int64_t v_ns);
/* The p-quantile (0..1) of a histogram in us; 0 when empty. */
double vx_hist_pct(const uint32_t *h, uint64_t n, double p);

struct vsaexec;
/* Fill the back buffer of x->snap from the loop's state and publish it. */
void vx_snapshot(struct vsaexec *x);
/* Print the one-line summary 'vsaexec: summary key=value ...' on f. */
void vx_print_summary(const struct vsaexec *x, FILE *f, int exit_code, const char *end_reason,
                      uint64_t bridge_rejected, uint64_t bridge_swaps_refused, int use_lcm);

#endif
