/* cli_args.c -- see cli_args.h. */
#include "cli_args.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>

/* Parse a finite double at s; *end gets the first unparsed character. Leading
 * white space is refused (strtod would skip it), as trailing characters are. */
static int double_prefix(const char *s, double *v, char **end)
{
    if (*s == ' ' || (*s >= '\t' && *s <= '\r')) return -1;
    errno = 0;
    double x = strtod(s, end);
    if (errno == ERANGE || *end == s || !isfinite(x)) return -1;
    *v = x;
    return 0;
}

int cli_double(const char *s, double *out)
{
    char *e;
    double v;
    if (s == NULL || double_prefix(s, &v, &e) || *e) return -1;
    *out = v;
    return 0;
}

int cli_double_in(const char *s, double lo, double hi, double *out)
{
    double v;
    if (cli_double(s, &v) || !(v >= lo && v <= hi)) return -1;
    *out = v;
    return 0;
}

int cli_ulong(const char *s, unsigned long lo, unsigned long hi, unsigned long *out)
{
    char *e;
    if (s == NULL || *s < '0' || *s > '9') return -1; /* no sign, no space: strtoul would take both */
    errno = 0;
    unsigned long v = strtoul(s, &e, 10);
    if (errno || *e || v < lo || v > hi) return -1;
    *out = v;
    return 0;
}

int cli_ulong_c(const char *s, unsigned long max, unsigned long *out)
{
    char *e;
    if (s == NULL || *s < '0' || *s > '9') return -1;
    errno = 0;
    unsigned long v = strtoul(s, &e, 0);
    if (errno || *e || v > max) return -1;
    *out = v;
    return 0;
}

int cli_double_list(const char *s, double *out, int max)
{
    int n = 0;
    if (s == NULL) return -1;
    for (;;) {
        char *e;
        double v;
        if (n == max || double_prefix(s, &v, &e)) return -1;
        out[n++] = v;
        if (*e == '\0') return n;
        if (*e != ',') return -1;
        s = e + 1;
    }
}
