/*
 * rt_setup.h -- the loop thread's real-time set-up (spec SYSTEM.md "Executor":
 * real-time scheduling and locked memory): SCHED_FIFO at --prio, mlockall,
 * /dev/cpu_dma_latency held at 0 us while running (the CPU stays out of deep
 * idle states, whose exit latency would show as wake-up latency), the loop
 * thread pinned to --cpu, and a report of whether the kernel is PREEMPT_RT.
 *
 * Without --no-rt every part that fails is fatal: an executor that silently runs
 * with normal scheduling on a robot is worse than one that refuses to start.
 */
#ifndef VSAEXEC_RT_SETUP_H
#define VSAEXEC_RT_SETUP_H

#include <stddef.h>

#include "options.h"

typedef struct {
    int dma_fd;                  /* /dev/cpu_dma_latency held open (-1: not held) */
    int preempt_rt;              /* 1: the running kernel is PREEMPT_RT */
    char summary[200];           /* one line for the start-up message */
} vx_rt;

/* Set up the calling thread as configured in *o. Returns 0, or -1 with the
 * failing step and its errno text in err (then nothing is held). With
 * o->rt == 0 only the PREEMPT_RT check and the --cpu pinning are done. */
int vx_rt_setup(vx_rt *rt, const vx_options *o, char *err, size_t errlen);

/* Make threads created from now on without an explicit stack size (ours, and
 * LCM's and glib's) get VX_THREAD_STACK bytes instead of RLIMIT_STACK (8 MiB):
 * mlockall would pin each of those stacks in RAM. Call before any thread starts.
 * Returns 0 or an errno value. */
int vx_rt_small_thread_stacks(void);
#define VX_THREAD_STACK (256 * 1024)

/* Give back what vx_rt_setup holds (the DMA latency request). */
void vx_rt_release(vx_rt *rt);

/* 1 if the running kernel is PREEMPT_RT (/sys/kernel/realtime, or uname -v). */
int vx_kernel_is_preempt_rt(void);

#endif
