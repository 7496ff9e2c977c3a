/*
 * rt_mailbox.h -- lock-free hand-over between the real-time loop and the LCM
 * thread, so the loop never blocks (executor/linux/README.md "Timing").
 *
 * rt_triple: a triple buffer. One writer (the loop) publishes a whole snapshot
 *   per tick with one atomic exchange; one reader (the LCM thread) takes the
 *   newest complete snapshot with one atomic exchange. Neither ever waits; the
 *   reader never sees a torn snapshot.
 * rt_ring: a single-producer single-consumer ring of fixed-size records
 *   (control requests LCM -> loop, results loop -> LCM). Push fails when full.
 *
 * C11 <stdatomic.h>; no allocation (storage is inside the structs).
 */
#ifndef VSA_RT_MAILBOX_H
#define VSA_RT_MAILBOX_H

#include <stdatomic.h>
#include <stddef.h>
#include <string.h>

#define RT_TRIPLE_DIRTY 4u

/* Declare a triple buffer type holding T. */
#define RT_TRIPLE(name, T)                                                         \
    typedef struct {                                                               \
        T slot[3];                                                                 \
        atomic_uint mid;   /* index of the middle slot | RT_TRIPLE_DIRTY */        \
        unsigned w, r;     /* writer's and reader's private slots */               \
    } name;                                                                        \
    static inline void name##_init(name *t)                                        \
    {                                                                              \
        memset(t->slot, 0, sizeof t->slot);                                        \
        t->w = 0; t->r = 1; atomic_init(&t->mid, 2u);                              \
    }                                                                              \
    /* Writer: the slot to fill, then name##_publish(). */                         \
    static inline T *name##_back(name *t) { return &t->slot[t->w]; }               \
    static inline void name##_publish(name *t)                                     \
    {                                                                              \
        t->w = atomic_exchange_explicit(&t->mid, t->w | RT_TRIPLE_DIRTY,           \
                                        memory_order_acq_rel) & 3u;                \
    }                                                                              \
    /* Reader: newest snapshot (or the previous one when nothing new); *fresh     \
     * tells which. */                                                             \
    static inline const T *name##_take(name *t, int *fresh)                        \
    {                                                                              \
        *fresh = 0;                                                                \
        if (atomic_load_explicit(&t->mid, memory_order_acquire) & RT_TRIPLE_DIRTY) { \
            t->r = atomic_exchange_explicit(&t->mid, t->r, memory_order_acq_rel) & 3u; \
            *fresh = 1;                                                            \
        }                                                                          \
        return &t->slot[t->r];                                                     \
    }

/* Declare an SPSC ring of N (power of two) records of type T. */
#define RT_RING(name, T, N)                                                        \
    typedef struct {                                                               \
        T rec[N];                                                                  \
        atomic_size_t head; /* next to write (producer) */                         \
        atomic_size_t tail; /* next to read (consumer) */                          \
    } name;                                                                        \
    static inline void name##_init(name *q) { atomic_init(&q->head, 0); atomic_init(&q->tail, 0); } \
    static inline int name##_push(name *q, const T *v)                             \
    {                                                                              \
        size_t h = atomic_load_explicit(&q->head, memory_order_relaxed);           \
        size_t t = atomic_load_explicit(&q->tail, memory_order_acquire);           \
        if (h - t >= (N)) return 0;                                                \
        q->rec[h & ((N) - 1)] = *v;                                                \
        atomic_store_explicit(&q->head, h + 1, memory_order_release);              \
        return 1;                                                                  \
    }                                                                              \
    static inline int name##_pop(name *q, T *v)                                    \
    {                                                                              \
        size_t t = atomic_load_explicit(&q->tail, memory_order_relaxed);           \
        size_t h = atomic_load_explicit(&q->head, memory_order_acquire);           \
        if (t == h) return 0;                                                      \
        *v = q->rec[t & ((N) - 1)];                                                \
        atomic_store_explicit(&q->tail, t + 1, memory_order_release);              \
        return 1;                                                                  \
    }

#endif
