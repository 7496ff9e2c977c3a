/*
 * vsa_config.h -- compile-time configuration of the portable executor core.
 *
 * Spec: shared/spec/SYSTEM.md, "Lookup table" and "Executor".
 *
 * Every maximum the core relies on lives here. A build may override any value
 * with -D on the command line or by providing "vsa_user_config.h" and defining
 * VSA_USER_CONFIG; the #error checks below refuse values outside the range the
 * code was written and tested for.
 *
 * Nothing in the core allocates: all storage is sized by these constants and
 * owned by the caller.
 */
#ifndef VSA_CONFIG_H
#define VSA_CONFIG_H

#ifdef VSA_USER_CONFIG
#include "vsa_user_config.h"
#endif

/* Number of channels in a table and in the executor: phi1..phi3 are the primary
 * joint angles, phi4..phi6 the VSA actuator positions. Fixed by the format. */
#define VSA_NUM_CHANNELS 6
/* Number of joint controllers; channel c belongs to joint (c % VSA_NUM_JOINTS). */
#define VSA_NUM_JOINTS 3

/* Largest knot count the reader accepts. Bounds the binary search in
 * vsa_table_eval() to ceil(log2(VSA_MAX_KNOTS)) iterations and the table size
 * to 456 + 52 * VSA_MAX_KNOTS bytes (213 KiB at 4096). */
#ifndef VSA_MAX_KNOTS
#define VSA_MAX_KNOTS 4096u
#endif
/* Smallest knot count the reader accepts (a periodic cubic needs a few). */
#ifndef VSA_MIN_KNOTS
#define VSA_MIN_KNOTS 4u
#endif
/* Largest |winding| (whole turns per cycle) a channel may carry. */
#ifndef VSA_MAX_WINDING
#define VSA_MAX_WINDING 16
#endif
/* Largest |position| (rad) and |dphi/du| (rad per unit phase) the reader
 * accepts in limits, scales and speeds: anything beyond is "absurd". */
#ifndef VSA_MAX_ABS_POSITION
#define VSA_MAX_ABS_POSITION 1.0e4
#endif
#ifndef VSA_MAX_ABS_SLOPE
#define VSA_MAX_ABS_SLOPE 1.0e5
#endif
/* Coarsest quantisation step the reader accepts for positions (rad per LSB):
 * the format promises a resolution far below the default tolerance 1e-4 rad. */
#ifndef VSA_MAX_POS_SCALE
#define VSA_MAX_POS_SCALE 1.0e-6
#endif

/* The reader builds a uniform-cell index of 2^VSA_INDEX_BITS cells inside
 * vsa_table (2 bytes per cell) so that vsa_table_segment() searches only the
 * knots of one cell: constant time independent of the knot count for tables
 * with at most a few knots per cell, and never more than
 * ceil(log2(VSA_MAX_KNOTS)) + 1 steps. */
#ifndef VSA_INDEX_BITS
#define VSA_INDEX_BITS 7
#endif

#if (VSA_INDEX_BITS < 0) || (VSA_INDEX_BITS > 12)
#error "VSA_INDEX_BITS must be within [0, 12]"
#endif
#if (VSA_MAX_KNOTS < 8u) || (VSA_MAX_KNOTS > 65536u)
#error "VSA_MAX_KNOTS must be within [8, 65536]"
#endif
#if (VSA_MIN_KNOTS < 4u) || (VSA_MIN_KNOTS > VSA_MAX_KNOTS)
#error "VSA_MIN_KNOTS must be within [4, VSA_MAX_KNOTS]"
#endif
#if (VSA_MAX_WINDING < 0) || (VSA_MAX_WINDING > 1000)
#error "VSA_MAX_WINDING must be within [0, 1000]"
#endif
#if (VSA_NUM_CHANNELS != 2 * VSA_NUM_JOINTS)
#error "each joint has one primary and one VSA channel"
#endif

#endif /* VSA_CONFIG_H */
