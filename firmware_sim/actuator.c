/*
 * actuator.c -- first-order lag with speed and position limits (see actuator.h).
 */
#include "actuator.h"

void actuator_step(actuator *a, double goal, double ff, double tau, double t, double dt)
{
    a->limited = 0;
    if (a->stuck_at >= 0 && t >= a->stuck_at) { a->v = 0; return; }
    double v = (goal - a->x) / tau + ff;
    if (v > a->vmax) { v = a->vmax; a->limited = 1; }
    if (v < -a->vmax) { v = -a->vmax; a->limited = 1; }
    a->v = v;
    a->x += v * dt;
    if (a->x > a->pmax) { a->x = a->pmax; a->v = 0; a->limited = 1; }
    if (a->x < a->pmin) { a->x = a->pmin; a->v = 0; a->limited = 1; }
}

double actuator_sensor(const actuator *a, double t)
{
    return a->x + (a->fb_offset_at >= 0 && t >= a->fb_offset_at ? a->fb_offset : 0.0);
}
