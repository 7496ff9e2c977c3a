/*
 * vsa_math.h -- the executor core's small math helpers, in one place (internal:
 * included by the core's .c files and by tests, not part of the public API).
 *
 * Everything here is integer or IEEE-754 binary32 arithmetic, or a pure bit
 * test on a binary64 pattern (no double arithmetic; vsa_absd alone, for the
 * host's double reference), so a Cortex-M4F build that uses these helpers
 * links no soft-float double routine (executor/README.md, "The numeric
 * profile"). The functions are constant time, pure and defined for every
 * input (no undefined shifts or overflows) unless stated; the per-tick ones are
 * static inline, the longer ones of rare paths (the 64-bit conversions, the
 * 128-bit product and division, the square root, the saturating rounding) have
 * one copy in vsa_math.c, shared by every caller instead of inlined into each
 * (flash on the MCU).
 */
#ifndef VSA_MATH_H
#define VSA_MATH_H

#include <stdint.h>

#include "vsa_config.h"

#if defined(__SSE2__) && VSA_NUM_CHANNELS == 6
#include <emmintrin.h>
#define VSA_MASK_SSE2 1
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* Powers of two, exact in binary32 (and in binary64 for the host's reference). */
#define VSA_F32_2POW32 4294967296.0f
#define VSA_F32_2POWM32 2.3283064365386963e-10f
#define VSA_F32_2POWM64 5.42101086242752217e-20f
#define VSA_F64_2POW32 4294967296.0
#define VSA_F64_2POW64 18446744073709551616.0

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

/* |x| for x > INT64_MIN. */
static inline int64_t vsa_abs64(int64_t x) { return x < 0 ? -x : x; }
/* |x| of a binary64 value: for the host's double reference (vsa_ref.c) only;
 * nothing on the MCU calls it, so it generates no code there. */
static inline double vsa_absd(double x) { return x < 0.0 ? -x : x; }

/* |x| of a binary32 value (the sign bit cleared: one instruction where the
 * target has it; -0 gives +0, NaN stays NaN). */
static inline float vsa_fabsf(float x)
{
#if defined(__GNUC__)
    return __builtin_fabsf(x);
#else
    return vsa_f32_from_bits(vsa_f32_bits(x) & 0x7FFFFFFFu);
#endif
}

/* The int32 nearest to x, halves away from zero, as sign(x) trunc(fl(|x| + 0.5)):
 * one binary32 add and one truncating conversion, identical on every IEEE-754
 * binary32 target. Exact whenever |x| + 0.5 is itself a binary32; where that
 * sum rounds (x just below a half, or |x| >= 2^23) the result may be one
 * further from zero (0.5 - 2^-25 gives 1), so the error is at most half a
 * count plus half a binary32 spacing at |x| + 0.5 (the u |x| of the budget in
 * vsa_interp.c). Saturates outside the int32 range (x >= 2147483520, the
 * largest binary32 below 2^31, gives INT32_MAX; x <= -2^31 gives INT32_MIN);
 * NaN gives 0. */
int32_t vsa_round_f32(float x);

/* Bits needed for v: 0 for 0, else one more than the index of the highest bit set. */
static inline unsigned vsa_bit_length32(uint32_t v)
{
#if defined(__GNUC__)
    return (v == 0u) ? 0u : 32u - (unsigned)__builtin_clz(v);
#else
    unsigned n = 0u;
    for (; v != 0u; v >>= 1) n++;
    return n;
#endif
}

/* vsa_round_f32(x) for |x| < 2147483520, which the caller proves (no range
 * test): x + copysign(0.5, x), truncated, is the same value (x + 0.5 for
 * x >= +0; for x < 0, x - 0.5 = -(|x| + 0.5) exactly as rounding is
 * symmetric), and straight-line code that vectorises. */
static inline int32_t vsa_round_f32_in_range(float x)
{
#if defined(__GNUC__)
    return (int32_t)(x + __builtin_copysignf(0.5f, x));
#else
    return (int32_t)(x + vsa_f32_from_bits(0x3F000000u | (vsa_f32_bits(x) & 0x80000000u)));
#endif
}

/* (float)v, rounded to nearest even like the C conversion, without a 64-bit
 * conversion routine: a 32-bit conversion of the top 32 significant bits with
 * the bits shifted out folded into the lowest one (a sticky bit: it decides
 * the rounding exactly as the discarded bits would), then an exact scaling by
 * 2^s. Where the target converts 64-bit integers itself (x86-64, AArch64) the
 * cast is the same value and faster. */
float vsa_u64_to_f32_sticky(uint64_t v);

static inline float vsa_u64_to_f32(uint64_t v)
{
#if defined(__x86_64__) || defined(__aarch64__)
    return (float)v;
#else
    return vsa_u64_to_f32_sticky(v);
#endif
}

/* (uint64_t)x, truncating, for 0 <= x < 2^64 (the caller bounds x; NaN and
 * negative x give 0), without a conversion through double: below 2^32 one
 * 32-bit conversion; above, x is an integer and its bits give it exactly,
 * the 24-bit significand shifted by the exponent. */
uint64_t vsa_f32_to_u64(float x);

/* |x| as an unsigned 32-bit magnitude, for every int32 (|INT32_MIN| = 2^31). */
static inline uint32_t vsa_abs32u(int32_t x) { return (x < 0) ? 0u - (uint32_t)x : (uint32_t)x; }

/* |x| > lim, for 0 <= lim < 2^31, without forming |x|: x + lim (modulo 2^32)
 * leaves [0, 2 lim] exactly when x leaves [-lim, lim] (below, it wraps to at
 * least 2^31 + lim > 2 lim). One add and one compare. */
static inline int vsa_abs_exceeds32(int32_t x, uint32_t lim) { return (uint32_t)x + lim > 2u * lim; }

/* The per-channel range checks of the tick as one bit mask each, bit c for
 * channel c < VSA_NUM_CHANNELS (the checks are the same comparison, so one
 * piece of code serves them; vectorised where the target has SSE2, four and
 * two lanes, the same result as the scalar loop):
 *   vsa_outside_mask: x[c] - lo[c] (modulo 2^32) > span[c], i.e. x[c] outside
 *     [lo[c], lo[c] + span[c]] taken modulo 2^32;
 *   vsa_exceeds_mask: |x[c] - ref[c]| > lim[c] (the difference modulo 2^32,
 *     as vsa_abs_exceeds32; 0 <= lim[c] < 2^31). */
static inline uint32_t vsa_outside_mask(const int32_t x[VSA_NUM_CHANNELS], const int32_t lo[VSA_NUM_CHANNELS],
                                        const uint32_t span[VSA_NUM_CHANNELS])
{
#if defined(VSA_MASK_SSE2)
    /* unsigned a > b as signed (a ^ 2^31) > (b ^ 2^31) */
    const __m128i bias = _mm_set1_epi32(INT32_MIN);
    const __m128i d0 = _mm_sub_epi32(_mm_loadu_si128((const __m128i *)(const void *)x),
                                     _mm_loadu_si128((const __m128i *)(const void *)lo));
    const __m128i d1 = _mm_sub_epi32(_mm_loadl_epi64((const __m128i *)(const void *)(x + 4)),
                                     _mm_loadl_epi64((const __m128i *)(const void *)(lo + 4)));
    const __m128i s0 = _mm_loadu_si128((const __m128i *)(const void *)span);
    const __m128i s1 = _mm_loadl_epi64((const __m128i *)(const void *)(span + 4));
    const __m128i g0 = _mm_cmpgt_epi32(_mm_xor_si128(d0, bias), _mm_xor_si128(s0, bias));
    const __m128i g1 = _mm_cmpgt_epi32(_mm_xor_si128(d1, bias), _mm_xor_si128(s1, bias));
    return (uint32_t)_mm_movemask_ps(_mm_castsi128_ps(g0)) |
           (((uint32_t)_mm_movemask_ps(_mm_castsi128_ps(g1)) & 3u) << 4);
#else
    uint32_t m = 0u;
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        if ((uint32_t)x[c] - (uint32_t)lo[c] > span[c]) m |= 1u << c;
    return m;
#endif
}

static inline uint32_t vsa_exceeds_mask(const int32_t x[VSA_NUM_CHANNELS], const int32_t ref[VSA_NUM_CHANNELS],
                                        const int32_t lim[VSA_NUM_CHANNELS])
{
#if defined(VSA_MASK_SSE2)
    /* (x - ref) + lim > 2 lim, unsigned, as vsa_abs_exceeds32 */
    const __m128i bias = _mm_set1_epi32(INT32_MIN);
    const __m128i l0 = _mm_loadu_si128((const __m128i *)(const void *)lim);
    const __m128i l1 = _mm_loadl_epi64((const __m128i *)(const void *)(lim + 4));
    const __m128i d0 = _mm_add_epi32(_mm_sub_epi32(_mm_loadu_si128((const __m128i *)(const void *)x),
                                                   _mm_loadu_si128((const __m128i *)(const void *)ref)), l0);
    const __m128i d1 = _mm_add_epi32(_mm_sub_epi32(_mm_loadl_epi64((const __m128i *)(const void *)(x + 4)),
                                                   _mm_loadl_epi64((const __m128i *)(const void *)(ref + 4))), l1);
    const __m128i g0 = _mm_cmpgt_epi32(_mm_xor_si128(d0, bias), _mm_xor_si128(_mm_add_epi32(l0, l0), bias));
    const __m128i g1 = _mm_cmpgt_epi32(_mm_xor_si128(d1, bias), _mm_xor_si128(_mm_add_epi32(l1, l1), bias));
    return (uint32_t)_mm_movemask_ps(_mm_castsi128_ps(g0)) |
           (((uint32_t)_mm_movemask_ps(_mm_castsi128_ps(g1)) & 3u) << 4);
#else
    uint32_t m = 0u;
    VSA_UNROLL_SPEED
    for (unsigned c = 0; c < VSA_NUM_CHANNELS; c++)
        if (vsa_abs_exceeds32((int32_t)((uint32_t)x[c] - (uint32_t)ref[c]), (uint32_t)lim[c])) m |= 1u << c;
    return m;
#endif
}

/* a + b and a * b, saturated at UINT32_MAX. */
static inline uint32_t vsa_sat_add_u32(uint32_t a, uint32_t b) { return (a > UINT32_MAX - b) ? UINT32_MAX : a + b; }
static inline uint32_t vsa_sat_mul_u32(uint32_t a, uint32_t b)
{
    const uint64_t p = (uint64_t)a * b;
    return (p > UINT32_MAX) ? UINT32_MAX : (uint32_t)p;
}

/* a + b (a >= INT32_MIN - b allowed) saturated to the int32 range. */
static inline int32_t vsa_sat_add_i32(int32_t a, int32_t b)
{
#if defined(__GNUC__)
    int32_t s; /* 32-bit add and overflow flag, no 64-bit sum */
    if (!__builtin_add_overflow(a, b, &s)) return s;
    return (b > 0) ? INT32_MAX : INT32_MIN;
#else
    const int64_t s = (int64_t)a + b;
    return (s > INT32_MAX) ? INT32_MAX : (s < INT32_MIN) ? INT32_MIN : (int32_t)s;
#endif
}

/* dst = src, one value per channel (int32 or binary32), as one struct copy:
 * load and store multiple on the M4 (two instructions for the six words,
 * against two per word for a loop), plain moves on the host. Access through a
 * struct with an array member of the element type is allowed (C11 6.5p7); the
 * arrays are distinct or equal, never partly overlapping. */
typedef struct {
    int32_t v[VSA_NUM_CHANNELS];
} vsa_channels_i32;
typedef struct {
    float v[VSA_NUM_CHANNELS];
} vsa_channels_f32;
static inline void vsa_copy_channels(int32_t dst[VSA_NUM_CHANNELS], const int32_t src[VSA_NUM_CHANNELS])
{
    *(vsa_channels_i32 *)(void *)dst = *(const vsa_channels_i32 *)(const void *)src;
}
static inline void vsa_copy_channels_f32(float dst[VSA_NUM_CHANNELS], const float src[VSA_NUM_CHANNELS])
{
    *(vsa_channels_f32 *)(void *)dst = *(const vsa_channels_f32 *)(const void *)src;
}

/* Number of bits set. */
static inline unsigned vsa_popcount32(uint32_t v)
{
    unsigned n = 0u;
    for (; v != 0u; v &= v - 1u) n++;
    return n;
}

/* Index of the lowest bit set of v != 0 (v == 0 gives 32). */
static inline unsigned vsa_lowest_bit(uint32_t v)
{
    if (v == 0u) return 32u;
#if defined(__GNUC__)
    return (unsigned)__builtin_ctz(v);
#else
    unsigned i = 0u;
    while (!(v & 1u)) v >>= 1, i++;
    return i;
#endif
}

/* Smallest r with r * r >= v, for v < 2^62 (bitwise integer square root,
 * 32 iterations: constant time, no libm). */
uint32_t vsa_ceil_sqrt_u64(uint64_t v);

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
void vsa_mul_64x64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo);

/* floor(a * b / d) for d > 0, saturated to UINT64_MAX when it does not fit
 * (d == 0 gives UINT64_MAX too). Bitwise long division of the 128-bit product:
 * 64 iterations; for rare events (init, the start of a slew or a stop), never
 * per tick. Also the core's one 64-bit division (b = 1): a 32-bit MCU then
 * links no 64-bit division routine (libgcc's is 700 bytes). */
uint64_t vsa_muldiv_u64(uint64_t a, uint64_t b, uint64_t d);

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

#ifdef __cplusplus
}
#endif
#endif /* VSA_MATH_H */
