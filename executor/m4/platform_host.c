/* platform_host.c -- the host side of platform.h: stdout, no markers, no stack
 * measurement; the table comes from table.S assembled for the host. */
#include <stdio.h>
#include <stdlib.h>

#include "platform.h"

void plat_write(const char *s, size_t n) { fwrite(s, 1, n, stdout); }

void plat_exit(int failed)
{
    fflush(stdout);
    exit(failed ? 1 : 0);
}

void plat_mark(unsigned m) { (void)m; }

uint32_t plat_stack_used(void) { return 0u; }
