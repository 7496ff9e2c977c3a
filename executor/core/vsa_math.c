/* vsa_math.c -- the out-of-line helpers of vsa_math.h (one copy each: they
 * serve rare paths, where a call costs nothing that matters). */
#include "vsa_math.h"

int32_t vsa_round_f32(float x)
{
    const float a = vsa_fabsf(x);
    if (a < 2147483520.0f) { /* the common case; false for NaN */
        const int32_t r = (int32_t)(a + 0.5f);
        return (x < 0.0f) ? -r : r;
    }
    if (!(x == x)) return 0;
    if (x > 0.0f) return INT32_MAX;
    return (x <= -2147483648.0f) ? INT32_MIN : -(int32_t)(a + 0.5f); /* -2147483520 itself */
}

float vsa_u64_to_f32_sticky(uint64_t v)
{
    const uint32_t hi = (uint32_t)(v >> 32), lo = (uint32_t)v;
    if (hi == 0u) return (float)lo;
    const unsigned s = vsa_bit_length32(hi); /* shift v right by s (1..32): 32 significant bits left */
    const uint32_t m = (s == 32u) ? (hi | (lo != 0u ? 1u : 0u))
                                  : ((hi << (32u - s)) | (lo >> s) | ((lo << (32u - s)) != 0u ? 1u : 0u));
    return (float)m * vsa_f32_from_bits((127u + s) << 23); /* 2^s, exact */
}

uint64_t vsa_f32_to_u64(float x)
{
    if (!(x >= 1.0f)) return 0u;
    if (x < 4294967296.0f) return (uint64_t)(uint32_t)x;
    const uint32_t b = vsa_f32_bits(x), e = (b >> 23) & 0xFFu; /* e >= 127 + 32 */
    if (e >= 127u + 64u) return UINT64_MAX;
    return (uint64_t)((b & 0x7FFFFFu) | 0x800000u) << (e - 150u);
}

uint32_t vsa_ceil_sqrt_u64(uint64_t v)
{
    uint64_t r = 0u;
    for (int b = 31; b >= 0; b--) {
        const uint64_t t = r | ((uint64_t)1u << b);
        if (t * t <= v) r = t;
    }
    return (uint32_t)((r * r < v) ? r + 1u : r);
}

void vsa_mul_64x64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t a0 = a & 0xFFFFFFFFu, a1 = a >> 32, b0 = b & 0xFFFFFFFFu, b1 = b >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xFFFFFFFFu) + (p10 & 0xFFFFFFFFu);
    *lo = (p00 & 0xFFFFFFFFu) | (mid << 32);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
}

uint64_t vsa_muldiv_u64(uint64_t a, uint64_t b, uint64_t d)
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
