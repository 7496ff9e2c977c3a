/* rt_setup.c -- the loop thread's real-time set-up; see rt_setup.h. */
#define _GNU_SOURCE
#include "rt_setup.h"

#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/utsname.h>
#include <unistd.h>

int vx_kernel_is_preempt_rt(void)
{
    FILE *f = fopen("/sys/kernel/realtime", "r");
    if (f) {
        int v = 0;
        int n = fscanf(f, "%d", &v);
        fclose(f);
        if (n == 1 && v == 1) return 1;
    }
    struct utsname u;
    return uname(&u) == 0 && strstr(u.version, "PREEMPT_RT") != NULL;
}

int vx_rt_small_thread_stacks(void)
{
#ifdef __SANITIZE_THREAD__
    /* ThreadSanitizer's pthread_create refuses threads created from a changed
     * default attribute (EINVAL in glib's g_system_thread_new); its own stack
     * needs are larger anyway. The TSan build keeps the default stacks. */
    return 0;
#else
    pthread_attr_t a;
    int rc = pthread_attr_init(&a);
    if (rc) return rc;
    rc = pthread_attr_setstacksize(&a, VX_THREAD_STACK);
    if (!rc) rc = pthread_setattr_default_np(&a);
    pthread_attr_destroy(&a);
    return rc;
#endif
}

static int pin_cpu(int cpu, char *err, size_t errlen)
{
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (rc) snprintf(err, errlen, "--cpu %d: pthread_setaffinity_np: %s", cpu, strerror(rc));
    return rc ? -1 : 0;
}

int vx_rt_setup(vx_rt *rt, const vx_options *o, char *err, size_t errlen)
{
    rt->dma_fd = -1;
    rt->preempt_rt = vx_kernel_is_preempt_rt();
    if (o->cpu >= 0 && pin_cpu(o->cpu, err, errlen)) return -1;
    char cpu[32] = "not pinned";
    if (o->cpu >= 0) snprintf(cpu, sizeof cpu, "on CPU %d", o->cpu);
    const char *kernel = rt->preempt_rt ? "kernel PREEMPT_RT"
                                        : "kernel not PREEMPT_RT (expect a general-purpose kernel's wake-up latency)";
    if (!o->rt) {
        snprintf(rt->summary, sizeof rt->summary, "real-time set-up off (--no-rt), loop %s, %s", cpu, kernel);
        return 0;
    }
    struct sched_param sp = {.sched_priority = o->prio};
    int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc) {
        snprintf(err, errlen, "SCHED_FIFO priority %d: pthread_setschedparam: %s (run as root or with CAP_SYS_NICE, "
                 "or pass --no-rt to run without real-time set-up)", o->prio, strerror(rc));
        return -1;
    }
    if (mlockall(MCL_CURRENT | MCL_FUTURE)) {
        snprintf(err, errlen, "mlockall: %s (raise RLIMIT_MEMLOCK or run as root, or pass --no-rt)", strerror(errno));
        return -1;
    }
    /* PM QoS: the request holds while the file stays open (Documentation/power/pm_qos_interface.rst). */
    int fd = open("/dev/cpu_dma_latency", O_WRONLY | O_CLOEXEC);
    int32_t zero = 0;
    if (fd < 0 || write(fd, &zero, sizeof zero) != (ssize_t)sizeof zero) {
        snprintf(err, errlen, "/dev/cpu_dma_latency: %s (run as root, or pass --no-rt)", strerror(errno));
        if (fd >= 0) close(fd);
        munlockall();
        return -1;
    }
    rt->dma_fd = fd;
    /* pre-fault the stack the loop may use (mlockall locks only what is mapped) */
    volatile unsigned char stack[64 * 1024];
    for (size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
    snprintf(rt->summary, sizeof rt->summary, "SCHED_FIFO %d, memory locked, CPU DMA latency 0 us held, loop %s, %s",
             o->prio, cpu, kernel);
    return 0;
}

void vx_rt_release(vx_rt *rt)
{
    if (rt->dma_fd >= 0) close(rt->dma_fd);
    rt->dma_fd = -1;
}
