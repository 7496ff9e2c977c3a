/*
 * platform.h -- what the image's scenario (run.c) needs from where it runs:
 * the Cortex-M4F under QEMU (platform_m4.c: startup, semihosting, markers for
 * the instruction-counting plugin) or the host (platform_host.c: stdout, no-op
 * markers). The same run.c and the same core sources build for both, so their
 * outputs can be compared byte for byte (executor/m4/README.md).
 */
#ifndef VSA_M4_PLATFORM_H
#define VSA_M4_PLATFORM_H

#include <stddef.h>
#include <stdint.h>

/* Append n bytes to the output (buffered; flushed by plat_exit). */
void plat_write(const char *s, size_t n);

/* Flush the output and end the program with exit status 0 (success) or 1. */
void plat_exit(int failed) __attribute__((noreturn));

/* Marker m for the instruction counter: 2r begins region r, 2r + 1 ends it
 * (executor/m4/insn_count.c). No effect on the host. */
void plat_mark(unsigned m);

/* Bytes of stack used so far (the deepest point, from a painted stack), or 0
 * where it is not measured (the host). */
uint32_t plat_stack_used(void);

/* The table the scenario runs (flash on the M4, the same bytes on the host). */
extern const uint8_t vsa_m4_table[];
extern const uint8_t vsa_m4_table_end[];

#endif /* VSA_M4_PLATFORM_H */
