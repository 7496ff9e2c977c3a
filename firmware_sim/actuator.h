/*
 * actuator.h -- the simulated actuator of one drive axis (spec SYSTEM.md
 * "firmware_sim"): a first-order lag of time constant tau toward a goal that
 * moves with a feed-forward speed, limited in speed and position, with the
 * faults a real axis has (stuck, sensor offset). Positions in rad, multi-turn.
 * Portable C11, no allocation.
 */
#ifndef VSA_ACTUATOR_H
#define VSA_ACTUATOR_H

typedef struct {
    double x, v;              /* position (rad, multi-turn), speed (rad/s) */
    double vmax, pmin, pmax;  /* limits */
    double stuck_at;          /* time from which it does not move (< 0: never) */
    double fb_offset_at;      /* time from which its sensor reads fb_offset off (< 0: never) */
    double fb_offset;
    int limited;              /* the last step hit the speed or position limit */
} actuator;

/* Advance by dt toward goal (with feed-forward speed ff) at time t. */
void actuator_step(actuator *a, double goal, double ff, double tau, double t, double dt);
/* What the sensor reports at time t (the position, plus the injected offset). */
double actuator_sensor(const actuator *a, double t);

#endif
