/*
 * loop.h -- vsaexec's fixed-step loop (spec SYSTEM.md "Executor"): wakes on
 * CLOCK_MONOTONIC with clock_nanosleep(TIMER_ABSTIME); in a tick that ends a
 * command period it sends SYNC first thing after waking; per tick it drains CAN,
 * takes at most one control request, steps the core (vsa_exec_step); at the end
 * of a command period it sends the targets for the next SYNC
 * (executor/linux/can_io.h); it publishes a snapshot every tick. No
 * allocation, no locks, no blocking calls but the sleep and non-blocking I/O.
 *
 * Overrun policy (executor/linux/README.md "Timing"): a wake-up later than one
 * whole tick counts every missed tick as an overrun; the core is stepped once
 * for each missed tick (phase and cycle count stay locked to the absolute clock,
 * no drift) and the CAN I/O happens once with the newest command. More than
 * 1000 missed ticks (the process was stopped) re-base the schedule on the
 * current time instead, counted the same way.
 */
#ifndef VSAEXEC_LOOP_H
#define VSAEXEC_LOOP_H

#include "vsaexec_ctx.h"

/* Set while the loop runs; exported (-rdynamic) so the test's LD_PRELOAD
 * allocation counter (tests/runtime/alloc_count.c) can tell loop from setup. */
extern volatile int vsa_rt_in_loop;

/* Install the SIGINT/SIGTERM handlers the loop reacts to (a controlled stop). */
void vx_install_signals(void);
/* 1 once SIGINT or SIGTERM arrived (the drives' start-up stops on it). */
int vx_loop_signalled(void);

/* Run the loop until the run ends; returns the exit code (EXIT_* of vsaexec.c's
 * usage text) and sets *end_reason to a static string naming why it ended. */
int vx_loop_run(vsaexec *x, const char **end_reason);

/* Exit codes (vx_options_usage). */
enum { VX_EXIT_OK = 0, VX_EXIT_RUNTIME = 1, VX_EXIT_USAGE = 2, VX_EXIT_TABLE = 3, VX_EXIT_START = 4, VX_EXIT_FAULT = 5 };

#endif
