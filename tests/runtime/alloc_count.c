/*
 * alloc_count.so -- LD_PRELOAD helper for test_runtime_loop.py: counts malloc,
 * calloc and realloc calls made by the loop thread (the main thread) while
 * vsaexec's exported flag `vsa_rt_in_loop` is set, and prints
 * "alloc-check: N allocations in the loop" on exit. Spec: the executor
 * allocates nothing after start (executor/linux/README.md "Timing").
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/syscall.h>
#include <unistd.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);

static volatile int *flag;
static atomic_ulong count;
static int count_all;   /* ALLOC_COUNT_ALL=1: every main-thread allocation (checks the checker) */

__attribute__((constructor)) static void init(void)
{
    count_all = getenv("ALLOC_COUNT_ALL") != NULL;
    flag = dlsym(RTLD_DEFAULT, "vsa_rt_in_loop");
}

static void note(void)
{
    if (flag && (*flag || count_all) && syscall(SYS_gettid) == getpid()) atomic_fetch_add(&count, 1);
}

void *malloc(size_t n) { note(); return __libc_malloc(n); }
void *calloc(size_t a, size_t b) { note(); return __libc_calloc(a, b); }
void *realloc(void *p, size_t n) { note(); return __libc_realloc(p, n); }

__attribute__((destructor)) static void fini(void)
{
    fprintf(stderr, "alloc-check: %s %lu allocations in the loop\n", flag ? "flag found," : "NO FLAG,",
            (unsigned long)atomic_load(&count));
}
