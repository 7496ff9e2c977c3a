/*
 * vsa_math.h -- the executor core's small math helpers, in one place (internal:
 * included by the core's .c files and by tests, not part of the public API).
 *
 * Everything here is integer or IEEE-754 binary32 arithmetic, or a pure bit
 * test on a binary64 pattern (no double arithmetic), so a Cortex-M4F build
 * that uses these helpers links no soft-float double routine (executor/README.md,
 * "The numeric profile"). All functions are static inline, constant time, pure
 * and defined for every input (no undefined shifts or overflows).
 */
#ifndef VSA_MATH_H
#define VSA_MATH_H

#include <stdint.h>

/* Bit patterns of floating-point values. Deviation (MISRA 19.2 style): a union
 * is used for type punning; C11 defines reading another member as
 * reinterpreting the bytes (6.5.2.3 footnote 95). */
typedef union {
    uint32_t u;
    float f;
} vsa_pun32;
typedef union {
    uint64_t u;
    double d;
} vsa_pun64;

static inline uint32_t vsa_f32_bits(float x)
{
    vsa_pun32 p;
    p.f = x;
    return p.u;
}

static inline float vsa_f32_from_bits(uint32_t u)
{
    vsa_pun32 p;
    p.u = u;
    return p.f;
}

/* 1 when the binary32 value is neither infinite nor NaN (exponent not all ones). */
static inline int vsa_finite_f32(float x) { return ((vsa_f32_bits(x) >> 23) & 0xFFu) != 0xFFu; }

/* 1 when the binary64 bit pattern is neither infinite nor NaN. */
static inline int vsa_finite_f64_bits(uint64_t bits) { return ((bits >> 52) & 0x7FFu) != 0x7FFu; }

/* |x| of a binary64 pattern compared with a limit pattern: 1 when |x| <= |limit|
 * for finite x. Positive binary64 values order like their bit patterns. */
static inline int vsa_f64_bits_abs_le(uint64_t bits, uint64_t limit_bits)
{
    return (bits & ~(UINT64_C(1) << 63)) <= (limit_bits & ~(UINT64_C(1) << 63));
}

static inline float vsa_absf(float x) { return x < 0.0f ? -x : x; }
static inline int64_t vsa_abs64(int64_t x) { return x < 0 ? -x : x; }

/* Nearest int32 of a binary32 value, halves away from zero; saturates outside
 * the int32 range, NaN gives 0. One add and one truncating conversion where it
 * matters (|x| < 2^31), identical on every IEEE-754 binary32 target. */
static inline int32_t vsa_round_f32(float x)
{
    if (!(x < 2147483520.0f)) return (x == x) ? INT32_MAX : 0;
    if (!(x > -2147483520.0f)) return INT32_MIN;
    return (int32_t)(x + (x >= 0.0f ? 0.5f : -0.5f));
}

/* floor(x / 2^s) for 0 <= s < 63, for every int64 x (an arithmetic right shift
 * of a negative number is implementation-defined in C, this is not). */
static inline int64_t vsa_floor_shift64(int64_t x, unsigned s)
{
    if (x >= 0) return (int64_t)((uint64_t)x >> s);
    return -(int64_t)(((uint64_t)(-(x + 1)) >> s)) - 1;
}

/* round(a * b / 2^32) for a < 2^63, b <= 2^32 (b == 2^32 gives a): the
 * fixed-point product of a Q0.64-scale value and a Q0.32 fraction, rounded to
 * nearest (halves up). */
static inline uint64_t vsa_mul_q32(uint64_t a, uint64_t b)
{
    if (b >= (UINT64_C(1) << 32)) return a;
    const uint64_t lo = (a & 0xFFFFFFFFu) * b, hi = (a >> 32) * b;
    return hi + ((lo + (UINT64_C(1) << 31)) >> 32); /* lo < 2^64 - 2^32: no overflow */
}

/* The 128-bit product a * b as two 64-bit halves. */
static inline void vsa_mul_64x64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t a0 = a & 0xFFFFFFFFu, a1 = a >> 32, b0 = b & 0xFFFFFFFFu, b1 = b >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xFFFFFFFFu) + (p10 & 0xFFFFFFFFu);
    *lo = (p00 & 0xFFFFFFFFu) | (mid << 32);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
}

/* floor(a * b / d) for d > 0, saturated to UINT64_MAX when it does not fit
 * (d == 0 gives UINT64_MAX too). Bitwise long division of the 128-bit product:
 * at most 128 iterations; for rare events (the start of a stop), never per tick. */
static inline uint64_t vsa_muldiv_u64(uint64_t a, uint64_t b, uint64_t d)
{
    uint64_t hi, lo, q = 0u, r = 0u;
    vsa_mul_64x64(a, b, &hi, &lo);
    if (d == 0u || hi >= d) return UINT64_MAX; /* quotient >= 2^64 */
    r = hi;
    for (unsigned i = 0; i < 64u; i++) {
        const uint64_t top = r >> 63;
        r = (r << 1) | (lo >> 63);
        lo <<= 1;
        q <<= 1;
        if (top != 0u || r >= d) {
            r -= d;
            q |= 1u;
        }
    }
    return q;
}

/* Smoothstep s(x) = 3x^2 - 2x^3 in Q0.32: x and the result in [0, 2^32]
 * (x >= 2^32 gives 2^32). Within one unit of 2^-32 (each product rounded to
 * nearest). */
static inline uint64_t vsa_smoothstep_q32(uint64_t x)
{
    if (x >= (UINT64_C(1) << 32)) return UINT64_C(1) << 32;
    const uint64_t half = UINT64_C(1) << 31;
    const uint64_t x2 = (x * x + half) >> 32; /* x < 2^32: x^2 + 2^31 < 2^64 */
    const uint64_t x3 = (x2 * x + half) >> 32;
    return 3u * x2 - 2u * x3; /* s(x) <= 1 and x3 <= x2: no wrap */
}

#endif /* VSA_MATH_H */
