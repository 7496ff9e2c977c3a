/*
 * periodic_spline.h -- the periodic cubic spline of the project, one piece of
 * code for every user: the table writer's reference curve (table_writer.c) and
 * the planner's sampled task x(t) (planner/src/task.cpp).
 *
 * Knots u[0] < u[1] < ... < u[m] span one period P = u[m] - u[0]. Each channel c
 * is y_c(u) = g_c(u) + slope_c * u with g_c periodic (g_c(u[m]) = g_c(u[0])) and
 * C2 across the wrap: the interpolating cubic spline of the values
 * g_c(u[i]) = y_c(u[i]) - slope_c * u[i], i = 0 .. m - 1, with periodic end
 * conditions. Its second derivatives M_i solve the cyclic tridiagonal system
 *   h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1}
 *       = 6 ((g_{i+1} - g_i) / h_i - (g_i - g_{i-1}) / h_{i-1}),   h_i = u[i+1] - u[i]
 * (indices modulo m), solved by the Thomas algorithm with a Sherman-Morrison
 * correction for the two corner entries. A slope lets a channel that winds (a
 * joint angle that returns turned by 2 pi k) be splined without a jump.
 *
 * Host only (allocates). Reentrant: a built spline is read-only.
 */
#ifndef VSA_PERIODIC_SPLINE_H
#define VSA_PERIODIC_SPLINE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    size_t m;        /* intervals; knots u[0..m] */
    size_t nch;      /* channels */
    const double *u; /* m + 1 knots: the caller's array, which must outlive the spline */
    double *g;       /* m + 1 detrended values per channel: g[c*(m+1) + i], g[m] = g[0] */
    double *M;       /* m + 1 second derivatives per channel (M[m] = M[0]) */
    double *slope;   /* nch linear trends */
} vsa_pspline;

/* Builds the spline of nch channels through y[i*nch + c] at u[i], i = 0 .. m-1
 * (row m is implied by periodicity: y_c(u[m]) = y_c(u[0]) + slope_c (u[m] - u[0])),
 * with trends slope[c] (NULL: all 0). Needs m >= 3 and strictly increasing u.
 * Returns 0, or -1 when out of memory or the arguments are invalid (*s then holds
 * nothing to free). */
int vsa_pspline_build(vsa_pspline *s, const double *u, size_t m, size_t nch, const double *y, const double *slope);

/* Frees what vsa_pspline_build allocated; safe on a zeroed or freed spline. */
void vsa_pspline_free(vsa_pspline *s);

/* The interval i (u[i] <= x < u[i+1]) holding x, clamped to 0 .. m-1. */
size_t vsa_pspline_find(const vsa_pspline *s, double x);

/* Values (p, nch entries, may be NULL) and first derivatives (dp, may be NULL) of
 * every channel at x in [u[0], u[m]] (trend included; no reduction modulo the
 * period: the caller reduces x when it wants the periodic continuation). */
void vsa_pspline_eval(const vsa_pspline *s, double x, double *p, double *dp);

#ifdef __cplusplus
}
#endif
#endif /* VSA_PERIODIC_SPLINE_H */
