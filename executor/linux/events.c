/* events.c -- the loop's event log; see events.h. */
#include "events.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "lcm_bridge.h"

void vx_events_init(vx_events *ev, int quiet)
{
    memset(ev->last, 0, sizeof ev->last);
    ev->lost = 0;
    ev->last_ns = 0;
    ev->quiet = quiet;
    vx_event_ring_init(&ev->ring);
    atomic_init(&ev->stop, 0);
}

void vx_event(vx_events *ev, const char *fmt, ...)
{
    vx_event_line e;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e.msg, sizeof e.msg, fmt, ap);
    va_end(ap);
    memcpy(ev->last, e.msg, sizeof ev->last);
    ev->last_ns = rt_now_ns();
    if (!vx_event_ring_push(&ev->ring, &e)) ev->lost++;
}

static void *log_thread(void *arg)
{
    vx_events *ev = arg;
    vx_event_line e;
    for (;;) {
        int stop = atomic_load(&ev->stop);
        while (vx_event_ring_pop(&ev->ring, &e))
            if (!ev->quiet) fprintf(stderr, "vsaexec: %s\n", e.msg);
        if (stop) break;
        struct timespec ts = {0, 5000000};
        nanosleep(&ts, NULL);
    }
    return NULL;
}

int vx_events_start(vx_events *ev)
{
    return pthread_create(&ev->thread, NULL, log_thread, ev);
}

void vx_events_stop(vx_events *ev)
{
    atomic_store(&ev->stop, 1);
    pthread_join(ev->thread, NULL);
}
