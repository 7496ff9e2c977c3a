/*
 * platform_m4.c -- the Cortex-M4F side of platform.h for QEMU's mps2-an386:
 * vector table, reset (FPU on, .data copied, .bss zeroed, stack painted), ARM
 * semihosting for output and exit, the markers of the instruction counter, and
 * the two memory functions the core's struct copies call.
 *
 * Semihosting (ARM's "Semihosting for AArch32 and AArch64"): BKPT 0xAB with the
 * operation in r0 and its parameter block in r1; QEMU serves it with
 * -semihosting-config enable=on,target=native.
 */
#include <stdint.h>

#include "platform.h"

extern int main(void);
extern uint32_t vsa_m4_data_start, vsa_m4_data_end, vsa_m4_data_load, vsa_m4_bss_start, vsa_m4_bss_end;
extern uint32_t vsa_m4_stack_bottom, vsa_m4_stack_top;
extern void vsa_m4_marks(void);

#define SYS_OPEN 0x01u
#define SYS_WRITE 0x05u
#define SYS_EXIT 0x18u
#define ADP_STOPPED_APPLICATION_EXIT 0x20026u
#define ADP_STOPPED_RUNTIME_ERROR 0x20023u
#define STACK_PAINT 0x5AA5C33Cu

static uint32_t semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static char out_buf[8192];
static uint32_t out_len;
static uint32_t out_handle = UINT32_MAX;

static void flush(void)
{
    if (out_len == 0u) return;
    if (out_handle == UINT32_MAX) {
        /* ":tt" opened for writing is the console (the host's stdout) */
        const uint32_t args[3] = {(uint32_t)(uintptr_t)":tt", 4u /* "w" */, 3u};
        out_handle = semihost(SYS_OPEN, args);
    }
    const uint32_t args[3] = {out_handle, (uint32_t)(uintptr_t)out_buf, out_len};
    (void)semihost(SYS_WRITE, args);
    out_len = 0u;
}

void plat_write(const char *s, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        if (out_len == sizeof out_buf) flush();
        out_buf[out_len++] = s[i];
    }
}

void plat_exit(int failed)
{
    flush();
    for (;;) (void)semihost(SYS_EXIT, (const void *)(uintptr_t)(failed ? ADP_STOPPED_RUNTIME_ERROR
                                                                       : ADP_STOPPED_APPLICATION_EXIT));
}

void plat_mark(unsigned m)
{
    /* marker m is at vsa_m4_marks + 4 m; bit 0 set: a Thumb call */
    void (*f)(void) = (void (*)(void))((uintptr_t)vsa_m4_marks + 4u * m);
    f();
}

uint32_t plat_stack_used(void)
{
    const uint32_t *p = &vsa_m4_stack_bottom;
    while (p < &vsa_m4_stack_top && *p == STACK_PAINT) p++;
    return (uint32_t)((uintptr_t)&vsa_m4_stack_top - (uintptr_t)p);
}

/* What GCC calls for struct copies and clears (-ffreestanding still may). */
void *memcpy(void *dst, const void *src, unsigned int n)
{
    uint8_t *d = dst;
    const uint8_t *s = src;
    while (n--) *d++ = *s++;
    return dst;
}

void *memset(void *dst, int v, unsigned int n)
{
    uint8_t *d = dst;
    while (n--) *d++ = (uint8_t)v;
    return dst;
}

void *memmove(void *dst, const void *src, unsigned int n)
{
    uint8_t *d = dst;
    const uint8_t *s = src;
    if (d < s)
        while (n--) *d++ = *s++;
    else
        while (n--) d[n] = s[n];
    return dst;
}

void vsa_m4_reset(void) __attribute__((noreturn));
void vsa_m4_reset(void)
{
    /* the FPU first (CPACR: full access to CP10 and CP11), before any float */
    volatile uint32_t *cpacr = (volatile uint32_t *)0xE000ED88u;
    *cpacr |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    for (uint32_t *s = &vsa_m4_data_load, *d = &vsa_m4_data_start; d < &vsa_m4_data_end;) *d++ = *s++;
    for (uint32_t *d = &vsa_m4_bss_start; d < &vsa_m4_bss_end;) *d++ = 0u;
    /* paint the stack below this frame, for plat_stack_used() */
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    for (uint32_t *d = &vsa_m4_stack_bottom; (uintptr_t)d < sp - 64u; d++) *d = STACK_PAINT;
    plat_exit(main() != 0);
}

static void fault(void)
{
    static const char msg[] = "m4: FAULT (hard fault or unexpected exception)\n";
    plat_write(msg, sizeof msg - 1u);
    plat_exit(1);
}

/* The vector table (ARMv7-M): initial stack pointer, reset, then the faults. */
__attribute__((section(".vsa_m4_vectors"), used)) static void (*const vectors[16])(void) = {
    (void (*)(void))(uintptr_t)&vsa_m4_stack_top, vsa_m4_reset, fault, fault, fault, fault, fault, 0, 0, 0, 0,
    fault, fault, 0, fault, fault,
};
