/*
 * options.h -- vsaexec's command line: the options, their defaults, --help.
 */
#ifndef VSAEXEC_OPTIONS_H
#define VSAEXEC_OPTIONS_H

#include <stdio.h>

typedef struct {
    const char *table, *can, *lcm_url, *name;
    const char *timing_log;      /* --timing-log FILE: the overruns as CSV at exit (NULL: none) */
    unsigned rate_hz, cmd_hz;
    double period_s, state_rate, vmax[6], amax[6], meas_margin, duration_s;
    double watchdog_ms;          /* > 0: --watchdog-ms given (rounded up to command periods) */
    unsigned watchdog_periods;   /* feedback watchdog, command periods */
    unsigned overrun_periods;    /* a stall longer than this quick-stops (OVERRUN), command periods */
    double start_timeout_s;      /* WAIT_FEEDBACK gives up after this */
    double following_window;     /* rad; 0: derived from the table's speeds; < 0: off */
    long cycles;                 /* -1: unbounded */
    int wait_start, rt, prio, bus_load_only, quiet;
    int cpu;                     /* CPU the loop thread is pinned to; -1: not pinned */
    /* CANopen (executor/protocol/PROTOCOL.md "Start-up") */
    unsigned nodes[3];           /* node ids of the drives of joints 1..3 */
    double follow_window;        /* following error window 0x6065, rad */
    double follow_timeout_ms;    /* following error time out 0x6066 */
    double drive_timeout_ms;     /* RPDO deadline 0x1400:05; floor of the heartbeat consumer times */
    double boot_timeout_s;       /* boot-up wait per node at start */
} vx_options;

/* Outcome of vx_options_parse. */
enum { VX_OPTIONS_RUN = 0, VX_OPTIONS_EXIT_OK, VX_OPTIONS_USAGE };

/* Fill *o with the defaults, then parse argv. Returns VX_OPTIONS_RUN when the
 * program should go on, VX_OPTIONS_EXIT_OK after --help (printed on stdout), or
 * VX_OPTIONS_USAGE after a message naming the bad option (usage on stderr). */
int vx_options_parse(vx_options *o, int argc, char **argv);

/* Print the usage text with examples and exit codes. */
void vx_options_usage(FILE *f);

#endif
