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

#include <stdint.h>

#ifdef VSA_USER_CONFIG
#include "vsa_user_config.h"
#endif

/* Number of channels in a table and in the executor: phi1..phi3 are the primary
 * joint angles, phi4..phi6 the VSA actuator positions. Fixed by the format. */
#define VSA_NUM_CHANNELS 6
/* Number of joint controllers; channel c belongs to joint (c % VSA_NUM_JOINTS). */
#define VSA_NUM_JOINTS 3

/* Largest knot count the reader accepts. Bounds the table to
 * 196 + 26 n + 24 ceil(n / 32) bytes (107 KiB at 4096; TABLE_FORMAT.md "Size")
 * and the segment search (vsa_interp_segment) to ceil(log2(VSA_MAX_KNOTS))
 * iterations. At most 65536: knot phases are Q0.16. */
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
/* Largest |position limit| the reader accepts, in counts of 2^-20 turn
 * (vsa_units.h): 2^30 counts = 1024 turns = 6434 rad. Keeps every in-cycle
 * position, plus a winding's turns, far inside int32. */
#ifndef VSA_MAX_ABS_POS_COUNTS
#define VSA_MAX_ABS_POS_COUNTS (INT32_C(1) << 30)
#endif
/* Largest max |dphi/du| the reader accepts, counts per unit phase: 2^30
 * (6434 rad per cycle, 6434 rad/s at a 1 s period: far beyond any actuator).
 * Keeps every knot slope, and a segment's motion, within int32. */
#ifndef VSA_MAX_SLOPE_COUNTS
#define VSA_MAX_SLOPE_COUNTS (UINT32_C(1) << 30)
#endif

/* Lanes of the cursor's per-channel arrays (vsa_interp.h): the channels
 * rounded up to whole SIMD vectors where the target has them, so that the
 * six Horner evaluations vectorise; the extra lanes hold zeros and are never
 * output, and every lane computes the same operations, so the results do not
 * depend on the lane count. */
#ifndef VSA_EVAL_LANES
#if defined(__SSE2__) || defined(__ARM_NEON) || defined(__ALTIVEC__)
#define VSA_EVAL_LANES 8
#else
#define VSA_EVAL_LANES VSA_NUM_CHANNELS
#endif
#endif

/* VSA_UNROLL before a loop over the channels or joints: unroll it completely.
 * The executor's tick runs a few such loops of six short iterations, where
 * the loop's own increment, compare and branch would be a quarter of the work
 * on the MCU (executor/m4/README.md, "Instructions per tick"); those whose
 * unrolling saves the most instructions per byte of flash have VSA_UNROLL,
 * the others VSA_UNROLL_SPEED, which unrolls only in a build that does not
 * optimise for size (the host's -O2, not the MCU's -Os). Define VSA_UNROLL
 * empty for the smallest code (-DVSA_UNROLL=). */
#ifndef VSA_UNROLL
#if defined(__clang__)
#define VSA_UNROLL _Pragma("clang loop unroll(full)")
#elif defined(__GNUC__)
#define VSA_UNROLL _Pragma("GCC unroll 8")
#else
#define VSA_UNROLL
#endif
#endif
/* VSA_COLD before a function of a rare path (a table's validation failing,
 * init, a request): never inlined, so that its several callers share one copy
 * instead of each carrying its own (flash on the MCU: executor/m4/README.md,
 * "Flash"). */
#if defined(__GNUC__) || defined(__clang__)
#define VSA_COLD __attribute__((noinline, cold))
#else
#define VSA_COLD
#endif
/* VSA_NOINLINE before a function of the tick that is smaller as a call than
 * inlined (its caller keeps fewer registers live), for a call's few
 * instructions (executor/m4/README.md, "Flash"): only in a build that
 * optimises for size, like VSA_UNROLL_SPEED; the host's -O2 inlines it. */
#if (defined(__GNUC__) || defined(__clang__)) && defined(__OPTIMIZE_SIZE__)
#define VSA_NOINLINE __attribute__((noinline))
#else
#define VSA_NOINLINE
#endif
#ifndef VSA_UNROLL_SPEED
#if defined(__OPTIMIZE_SIZE__)
#define VSA_UNROLL_SPEED
#else
#define VSA_UNROLL_SPEED VSA_UNROLL
#endif
#endif

/* The double view of a table and of the phase: limits and max |dphi/du| in rad
 * in vsa_channel_info, vsa_phase_u()/vsa_phase_rate() in double, and the double
 * reference evaluation of vsa_ref.h. For host tools and tests, and for a state
 * machine that still computes in double. 0 removes every double from the
 * table reader, the cursor and the phase accumulator (the Cortex-M4F image's
 * profile: executor/m4/README.md). */
#ifndef VSA_DOUBLE_VIEW
#define VSA_DOUBLE_VIEW 1
#endif

/* Table hot swap, VSA_REQ_SWAP_TABLE (vsa_exec.h "Periods, hot swap"): 1
 * keeps it (every host and Linux build); 0 leaves it out, SWAP_TABLE is then
 * refused with VSA_EXEC_ERR_UNSUPPORTED. SYSTEM.md ("Executor") does not ask
 * it of the core; the Cortex-M4F image builds with 0 for its flash
 * (executor/m4/README.md, "Flash": about 0.6 KB). */
#ifndef VSA_HOT_SWAP
#define VSA_HOT_SWAP 1
#endif

/* The reader builds a uniform-cell index of 2^VSA_INDEX_BITS cells inside
 * vsa_table (2 bytes per cell) so that the segment search looks only at the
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
#if (VSA_MAX_ABS_POS_COUNTS < 1) || (VSA_MAX_ABS_POS_COUNTS > (INT32_C(1) << 30))
#error "VSA_MAX_ABS_POS_COUNTS must be within [1, 2^30]"
#endif
#if (VSA_MAX_SLOPE_COUNTS < 1u) || (VSA_MAX_SLOPE_COUNTS > (UINT32_C(1) << 30))
#error "VSA_MAX_SLOPE_COUNTS must be within [1, 2^30]"
#endif
#if (VSA_EVAL_LANES < VSA_NUM_CHANNELS) || (VSA_EVAL_LANES > 64)
#error "VSA_EVAL_LANES must be within [VSA_NUM_CHANNELS, 64]"
#endif
#if (VSA_DOUBLE_VIEW != 0) && (VSA_DOUBLE_VIEW != 1)
#error "VSA_DOUBLE_VIEW must be 0 or 1"
#endif
#if (VSA_HOT_SWAP != 0) && (VSA_HOT_SWAP != 1)
#error "VSA_HOT_SWAP must be 0 or 1"
#endif
#if (VSA_NUM_CHANNELS != 2 * VSA_NUM_JOINTS)
#error "each joint has one primary and one VSA channel"
#endif

#endif /* VSA_CONFIG_H */
