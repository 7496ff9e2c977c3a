/*
 * vsa_crc32.h -- CRC-32 (IEEE 802.3 / zlib / PNG): reflected polynomial
 * 0xEDB88320, initial value 0xFFFFFFFF, final XOR 0xFFFFFFFF.
 * Check value: vsa_crc32("123456789", 9) == 0xCBF43926.
 *
 * Spec: SYSTEM.md "Lookup table" (a checksum over everything); used by the table
 * reader (vsa_table.h) and the writer (executor/host/table_writer.h).
 *
 * Implementation: a 16-entry nibble table in flash (64 bytes), no RAM, no
 * allocation. Thread-safe and reentrant (pure functions).
 */
#ifndef VSA_CRC32_H
#define VSA_CRC32_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Continue a CRC over `len` bytes at `data`. Start with crc = 0 (not the raw
 * register value: the pre/post inversion is done inside), so that
 * vsa_crc32_update(vsa_crc32_update(0, a, n), b, m) == CRC of a||b.
 * Requires: data != NULL unless len == 0. Fails: never.
 * Complexity: linear in len (two table look-ups per byte). */
uint32_t vsa_crc32_update(uint32_t crc, const void *data, size_t len);

/* CRC-32 of one buffer; same as vsa_crc32_update(0, data, len). */
uint32_t vsa_crc32(const void *data, size_t len);

#ifdef __cplusplus
}
#endif
#endif /* VSA_CRC32_H */
