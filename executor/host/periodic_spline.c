/* periodic_spline.c -- the periodic cubic spline; see periodic_spline.h. */
#include "periodic_spline.h"

#include <stdlib.h>
#include <string.h>

/* Solve the cyclic tridiagonal system a_i x_{i-1} + b_i x_i + c_i x_{i+1} = d_i
 * (indices mod m) by Sherman-Morrison; work arrays of size m. m >= 3. */
static int cyclic_solve(size_t m, const double *a, const double *b, const double *c, const double *d, double *x)
{
    double *bb = malloc(m * sizeof *bb), *u = malloc(m * sizeof *u), *z = malloc(m * sizeof *z),
           *cp = malloc(m * sizeof *cp), *y = malloc(m * sizeof *y);
    if (!bb || !u || !z || !cp || !y) {
        free(bb), free(u), free(z), free(cp), free(y);
        return -1;
    }
    double alpha = c[m - 1], beta = a[0], gamma = -b[0];
    memcpy(bb, b, m * sizeof *bb);
    bb[0] = b[0] - gamma;
    bb[m - 1] = b[m - 1] - alpha * beta / gamma;
    /* Thomas solves for two right-hand sides: d and u */
    for (size_t i = 0; i < m; i++) u[i] = 0.0;
    u[0] = gamma;
    u[m - 1] = alpha;
    double w = bb[0];
    cp[0] = c[0] / w;
    y[0] = d[0] / w;
    z[0] = u[0] / w;
    for (size_t i = 1; i < m; i++) {
        w = bb[i] - a[i] * cp[i - 1];
        cp[i] = (i + 1 < m) ? c[i] / w : 0.0;
        y[i] = (d[i] - a[i] * y[i - 1]) / w;
        z[i] = (u[i] - a[i] * z[i - 1]) / w;
    }
    for (size_t i = m - 1; i-- > 0;) {
        y[i] -= cp[i] * y[i + 1];
        z[i] -= cp[i] * z[i + 1];
    }
    double fact = (y[0] + beta * y[m - 1] / gamma) / (1.0 + z[0] + beta * z[m - 1] / gamma);
    for (size_t i = 0; i < m; i++) x[i] = y[i] - fact * z[i];
    free(bb), free(u), free(z), free(cp), free(y);
    return 0;
}

void vsa_pspline_free(vsa_pspline *s)
{
    free(s->g);
    free(s->M);
    free(s->slope);
    s->g = s->M = s->slope = NULL;
}

int vsa_pspline_build(vsa_pspline *s, const double *u, size_t m, size_t nch, const double *y, const double *slope)
{
    memset(s, 0, sizeof *s);
    if (m < 3 || nch == 0 || !u || !y) return -1;
    for (size_t i = 0; i < m; i++)
        if (!(u[i + 1] > u[i])) return -1;
    s->m = m;
    s->nch = nch;
    s->u = u;
    s->g = malloc(nch * (m + 1) * sizeof *s->g);
    s->M = malloc(nch * (m + 1) * sizeof *s->M);
    s->slope = malloc(nch * sizeof *s->slope);
    double *a = malloc(m * sizeof *a), *b = malloc(m * sizeof *b), *c = malloc(m * sizeof *c),
           *d = malloc(m * sizeof *d), *x = malloc(m * sizeof *x);
    int rc = 0;
    if (!s->g || !s->M || !s->slope || !a || !b || !c || !d || !x) {
        rc = -1;
        goto out;
    }
    for (size_t ch = 0; ch < nch; ch++) {
        s->slope[ch] = slope ? slope[ch] : 0.0;
        double *g = s->g + ch * (m + 1);
        for (size_t i = 0; i < m; i++) g[i] = y[i * nch + ch] - s->slope[ch] * u[i];
        g[m] = g[0]; /* periodic closure */
        for (size_t i = 0; i < m; i++) {
            size_t im = (i + m - 1) % m;
            double hm = u[im + 1] - u[im], h = u[i + 1] - u[i];
            double gm = (i == 0) ? g[m - 1] : g[i - 1];
            a[i] = hm;
            b[i] = 2.0 * (hm + h);
            c[i] = h;
            d[i] = 6.0 * ((g[i + 1] - g[i]) / h - (g[i] - gm) / hm);
        }
        if (cyclic_solve(m, a, b, c, d, x) != 0) {
            rc = -1;
            goto out;
        }
        double *M = s->M + ch * (m + 1);
        memcpy(M, x, m * sizeof *M);
        M[m] = M[0];
    }
out:
    free(a), free(b), free(c), free(d), free(x);
    if (rc != 0) vsa_pspline_free(s);
    return rc;
}

size_t vsa_pspline_find(const vsa_pspline *s, double x)
{
    size_t lo = 0, hi = s->m;
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (s->u[mid] <= x) lo = mid;
        else hi = mid;
    }
    return lo;
}

void vsa_pspline_eval(const vsa_pspline *s, double x, double *p, double *dp)
{
    size_t i = vsa_pspline_find(s, x);
    double u0 = s->u[i], u1 = s->u[i + 1], h = u1 - u0, A = u1 - x, B = x - u0;
    for (size_t ch = 0; ch < s->nch; ch++) {
        const double *g = s->g + ch * (s->m + 1), *M = s->M + ch * (s->m + 1);
        double c0 = g[i] / h - M[i] * h / 6.0, c1 = g[i + 1] / h - M[i + 1] * h / 6.0;
        double v = M[i] * A * A * A / (6.0 * h) + M[i + 1] * B * B * B / (6.0 * h) + c0 * A + c1 * B;
        double dv = -M[i] * A * A / (2.0 * h) + M[i + 1] * B * B / (2.0 * h) - c0 + c1;
        if (p) p[ch] = v + s->slope[ch] * x;
        if (dp) dp[ch] = dv + s->slope[ch];
    }
}
