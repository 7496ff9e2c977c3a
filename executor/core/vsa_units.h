/*
 * vsa_units.h -- the position and speed units at the executor core's boundary
 * and on the bus (spec SYSTEM.md "Executor": integer phase and turn counts;
 * "CAN": positions are absolute multi-turn integers).
 *
 * A position is an int32 count of 2^-20 turn (2*pi / 2^20 rad = 5.99e-6 rad per
 * count, 1,048,576 counts per turn), absolute and multi-turn: the count of a
 * joint two turns past zero is 2 * 2^20 plus its angle. A speed is an int32 in
 * counts per second. These are the units of the CiA 402 objects the executor
 * writes and reads (target position 0x607A, position actual value 0x6064,
 * velocity offset 0x60B1; executor/protocol/PROTOCOL.md), so the value that
 * leaves the core is the value on the wire.
 *
 * Range and wrap: int32 spans +-2^31 counts = +-2048 turns. A joint that winds
 * (the crank joint, one turn per cycle) passes that range after 2048 cycles;
 * its counter then wraps modulo 2^32, as a CiA 402 drive's position counter
 * does. Because 2^32 counts are a whole number of turns (4096), the wrapped
 * count is the same physical angle, so every comparison of two positions is
 * done on their difference modulo 2^32 (vsa_pos_diff), which is exact for any
 * two positions less than 2048 turns apart. Never compare two counts with < or
 * subtract them as plain integers.
 *
 * Resolution: half a count, 3.0e-6 rad, is the rounding error of a command;
 * it is part of the error budget against the table tolerance (1e-4 rad).
 *
 * Portable C11, header only; the double conversions are for host tools and
 * tests and generate no code where they are not called (the M4 build calls none).
 */
#ifndef VSA_UNITS_H
#define VSA_UNITS_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* log2 of the counts per turn. */
#define VSA_POS_TURN_BITS 20
/* Counts per turn (2*pi rad). */
#define VSA_POS_PER_TURN (INT32_C(1) << VSA_POS_TURN_BITS)
/* Radians per count, 2*pi / 2^20, as a double for host tools. */
#define VSA_RAD_PER_COUNT 5.9921124526782858e-06
/* Counts per radian, 2^20 / (2*pi). */
#define VSA_COUNTS_PER_RAD 166886.05360752725

/* a - b modulo 2^32, as a signed difference: exact for positions less than
 * 2048 turns apart, whatever wraps lie between them. Constant time. */
static inline int32_t vsa_pos_diff(int32_t a, int32_t b)
{
    return (int32_t)((uint32_t)a - (uint32_t)b);
}

/* a + d modulo 2^32 (a position moved by a signed count difference). */
static inline int32_t vsa_pos_add(int32_t a, int32_t d)
{
    return (int32_t)((uint32_t)a + (uint32_t)d);
}

/* Host tools: counts to radians (absolute, no wrap). */
static inline double vsa_pos_to_rad(int32_t counts) { return (double)counts * VSA_RAD_PER_COUNT; }

/* Host tools: radians to the nearest count; |rad| must stay below 2048 turns
 * (12868 rad), else the result is saturated to the int32 range. */
static inline int32_t vsa_pos_from_rad(double rad)
{
    double c = rad * VSA_COUNTS_PER_RAD;
    if (!(c < 2147483647.0)) return INT32_MAX;
    if (!(c > -2147483648.0)) return INT32_MIN;
    return (int32_t)(c >= 0.0 ? c + 0.5 : c - 0.5);
}

#ifdef __cplusplus
}
#endif
#endif /* VSA_UNITS_H */
