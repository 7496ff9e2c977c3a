/*
 * table_writer.h -- host-side lookup-table writer: adaptive knot selection,
 * quantisation, error measurement; plus the path CSV reader and the task hash
 * shared by the planner (vsaplan) and the table tool (vsatable).
 *
 * Spec: SYSTEM.md "Lookup table" (the planner chooses knots to meet an error
 * tolerance against the optimal path, default 1e-4 rad, and prints the size and
 * the achieved error); format: executor/TABLE_FORMAT.md; reader:
 * executor/core/vsa_table.h.
 *
 * Host only: allocates with malloc, uses stdio. Link build/lib/libvsahost.a and
 * build/lib/libvsacore.a (in that order) and -lm. Callable from C++ (extern "C").
 * Thread safety: every function is reentrant; no global state.
 *
 * How knots are chosen: the input rows are taken as samples of the optimal path;
 * the reference path is the periodic C2 cubic spline through them (of the
 * detrended phi(u) - 2*pi*k*u, so winding channels are periodic too). Knot
 * positions and slopes are the reference's values at the knot phases (Q0.32).
 * A greedy sweep from u = 0 makes every segment as long as possible (binary
 * search on its end phase) while its Hermite interpolant stays within a limit
 * of the reference on a selection grid (16 points per input interval and the
 * segment midpoint); a second candidate, halving segments from 8 uniform ones
 * and then removing knots that are not needed, is kept if it needs fewer knots.
 * The result is quantised, serialised, read back with the core's reader, and
 * its error measured on a different grid (32 points per input interval, offset
 * by half a step) against the reference and at every input row against the
 * input itself; if any channel exceeds the tolerance the limit (initially 0.95
 * of the tolerance, less the quantisation budget) is tightened and the search
 * repeated.
 *
 * Format version 2 (executor/TABLE_FORMAT.md): knot phases on the Q0.16 grid,
 * positions rounded to counts of 2^-20 turn and stored as int16 residuals of
 * the trapezoid prediction (a segment whose residual does not fit is split),
 * slopes as int16 with the smallest per-channel shift that fits. The error is
 * measured on the table as the executor evaluates it (the cursor of
 * executor/core/vsa_interp.h, int32 counts), so it includes the quantisation,
 * the binary32 evaluation and the rounding of the command; the selection limit
 * is 0.95 tolerance minus their budget (vsa_interp.c; report.budget), first
 * estimated at 1.5 counts.
 */
#ifndef VSA_TABLE_WRITER_H
#define VSA_TABLE_WRITER_H

#include <stddef.h>
#include <stdint.h>

#include "vsa_config.h"

#ifdef __cplusplus
extern "C" {
#endif

#define VSA_DEFAULT_TOLERANCE 1.0e-4 /* rad, actuator space */

typedef enum {
    VSA_WRITER_OK = 0,
    VSA_WRITER_ERR_ARG,          /* NULL pointer, fewer than 8 rows, bad parameter */
    VSA_WRITER_ERR_ROWS,         /* u not strictly increasing from 0 to 1 */
    VSA_WRITER_ERR_NONFINITE,    /* NaN or infinite sample */
    VSA_WRITER_ERR_NOT_PERIODIC, /* last row differs from first + 2*pi*k by more than the tolerance */
    VSA_WRITER_ERR_LIMITS,       /* the path leaves the given position limits */
    VSA_WRITER_ERR_TOLERANCE,    /* tolerance not met within max_knots */
    VSA_WRITER_ERR_NOMEM,
    VSA_WRITER_ERR_IO,           /* file could not be read or written (errno kept) */
    VSA_WRITER_ERR_FORMAT        /* CSV header or row malformed */
} vsa_writer_status;

typedef struct {
    double tolerance;                 /* max error, rad; default 1e-4 */
    double cost;                      /* planner's cost, stored in the header; default 0 */
    uint64_t task_hash;               /* e.g. vsa_fnv1a64 of the task file; default 0 */
    double pos_min[VSA_NUM_CHANNELS]; /* position limits, rad; non-finite (default) = */
    double pos_max[VSA_NUM_CHANNELS]; /*   VSA_WRITER_NO_LIMIT on that side */
    uint32_t max_knots;               /* default VSA_MAX_KNOTS */
} vsa_writer_params;

/* Stored when a limit is not given: +-(this) rad. */
#define VSA_WRITER_NO_LIMIT 1000.0

typedef struct {
    size_t size_bytes;                          /* table file size */
    uint32_t knot_count;
    int32_t winding[VSA_NUM_CHANNELS];          /* k detected per channel */
    double max_error[VSA_NUM_CHANNELS];         /* achieved, max over dense grid and input rows, rad */
    double max_error_rows[VSA_NUM_CHANNELS];    /* at the input rows against the input, rad */
    double max_abs_slope[VSA_NUM_CHANNELS];     /* max |dphi/du| of the table's interpolant */
    double pos_resolution[VSA_NUM_CHANNELS];    /* position quantisation step (one count), rad */
    double slope_resolution[VSA_NUM_CHANNELS];  /* slope quantisation step, rad per unit phase */
    double budget[VSA_NUM_CHANNELS];            /* bound on the error of quantisation, binary32
                                                   evaluation and rounding (vsa_interp.c), rad */
    uint32_t dense_points;                      /* evaluation points of the error measurement */
    uint32_t residual_splits;                   /* segments split because a position residual did
                                                   not fit int16 (TABLE_FORMAT.md "Knot values") */
    char message[256];                          /* failure detail (names the row/channel) */
} vsa_writer_report;

/* Defaults as documented in vsa_writer_params. */
void vsa_writer_params_default(vsa_writer_params *p);

/* Build a table from n_rows dense samples of one cycle.
 * u: n_rows phases, u[0] = 0 < u[1] < ... < u[n_rows-1] = 1 (not necessarily
 * uniform). phi: n_rows x 6, row-major (phi[r*6 + c]); the last row must equal
 * the first plus 2*pi*k_c (k_c integer, detected) within the tolerance.
 * On success *out_buf (free with vsa_writer_free) holds *out_len bytes of a
 * table that vsa_table_open() accepts, and *report (may be NULL) is filled.
 * On failure *out_buf = NULL and report->message says why.
 * Complexity: O(n_rows * knots) time at worst, O(n_rows) memory. */
vsa_writer_status vsa_table_build(const double *u, const double *phi, size_t n_rows, const vsa_writer_params *p,
                                  uint8_t **out_buf, size_t *out_len, vsa_writer_report *report);

/* Same, writing the table to `path` (via a temporary file and rename). */
vsa_writer_status vsa_table_build_file(const double *u, const double *phi, size_t n_rows,
                                       const vsa_writer_params *p, const char *path, vsa_writer_report *report);

void vsa_writer_free(void *buf);

/* Static message for a status. */
const char *vsa_writer_strerror(vsa_writer_status s);

/* Print the report as the planner and vsatable show it (size, knots, error per
 * channel). `f` is a FILE*; declared void* to keep stdio out of this header. */
void vsa_writer_report_print(const vsa_writer_report *r, void *f);

/* ---- path.csv (written by the planner) -------------------------------- */
/* Header exactly: t,qp1,qp2,qp3,qc1,qc2,qc3,phi1,phi2,phi3,phi4,phi5,phi6 */
#define VSA_PATH_CSV_HEADER "t,qp1,qp2,qp3,qc1,qc2,qc3,phi1,phi2,phi3,phi4,phi5,phi6"
#define VSA_PATH_CSV_COLUMNS 13

typedef struct {
    size_t n;     /* rows */
    double *t;    /* n phases */
    double *q;    /* n x 6: qp1..3, qc1..3 */
    double *phi;  /* n x 6: phi1..6 */
} vsa_path;

/* Read a path CSV. On failure returns ERR_IO (errno set), ERR_FORMAT or
 * ERR_NONFINITE with a message naming the line in err (size errlen), and
 * *path is empty. Free with vsa_path_free. */
vsa_writer_status vsa_path_csv_read(const char *filename, vsa_path *path, char *err, size_t errlen);
void vsa_path_free(vsa_path *path);

/* ---- task hash -------------------------------------------------------- */
/* FNV-1a 64-bit (offset basis 0xcbf29ce484222325, prime 0x100000001b3). */
uint64_t vsa_fnv1a64(const void *data, size_t len);
/* FNV-1a 64 of a file's bytes. Returns 0 on success, -1 with errno set. */
int vsa_hash_file(const char *filename, uint64_t *hash);

#ifdef __cplusplus
}
#endif
#endif /* VSA_TABLE_WRITER_H */
