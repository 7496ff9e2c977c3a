/*
 * cli_args.h -- the command-line value parsers shared by vsaexec, vsafw and
 * vsatable, so every tool refuses the same malformed numbers the same way.
 *
 * Each parser takes the whole string: trailing characters, an empty string, an
 * out-of-range or non-finite value are refused (return -1, *out untouched);
 * 0 means *out holds the value. No allocation, no global state.
 */
#ifndef VSA_CLI_ARGS_H
#define VSA_CLI_ARGS_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* A finite double (strtod syntax). */
int cli_double(const char *s, double *out);

/* A finite double within [lo, hi]. */
int cli_double_in(const char *s, double lo, double hi, double *out);

/* A decimal unsigned integer within [lo, hi]; a sign is refused. */
int cli_ulong(const char *s, unsigned long lo, unsigned long hi, unsigned long *out);

/* An unsigned integer in C syntax (decimal, 0x hexadecimal, 0 octal) within
 * [0, max]; a sign is refused. For object indices, codes and seeds. */
int cli_ulong_c(const char *s, unsigned long max, unsigned long *out);

/* A comma-separated list of at most max finite doubles ("1,2.5,-3"). Returns
 * the count (>= 1) or -1; out must have room for max values. */
int cli_double_list(const char *s, double *out, int max);

#ifdef __cplusplus
}
#endif
#endif /* VSA_CLI_ARGS_H */
