/*
 * events.h -- the loop's event log: the loop formats a line into a lock-free
 * ring (never blocks, counts what a full ring loses) and a thread of its own
 * prints the lines on stderr. The newest line is also kept for the LCM state.
 */
#ifndef VSAEXEC_EVENTS_H
#define VSAEXEC_EVENTS_H

#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>

#include "rt_mailbox.h"
#include "runtime.h"

typedef struct {
    char msg[RT_EVENT_MAX];
} vx_event_line;
RT_RING(vx_event_ring, vx_event_line, 64)

typedef struct {
    vx_event_ring ring;
    uint64_t lost;               /* lines a full ring dropped */
    char last[RT_EVENT_MAX];     /* the newest line */
    int64_t last_ns;             /* its CLOCK_MONOTONIC time */
    int quiet;                   /* 1: the thread prints nothing */
    atomic_int stop;
    pthread_t thread;
} vx_events;

/* Prepare the ring (before the loop starts). */
void vx_events_init(vx_events *ev, int quiet);
/* Start the printing thread. Returns 0 or an errno value. */
int vx_events_start(vx_events *ev);
/* Print what is left and join the thread. */
void vx_events_stop(vx_events *ev);
/* Log one line from the loop: formats into the ring without blocking or allocating. */
void vx_event(vx_events *ev, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

#endif
