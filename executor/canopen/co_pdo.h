/*
 * co_pdo.h -- PDO payloads (CiA 301 7.2.2): a mapping is a list of objects
 * (index, sub-index, length in bits) packed little-endian in order into the
 * frame's data bytes. The device builds its maps from the mapping parameter
 * objects (0x1600.. RPDO, 0x1A00.. TPDO); the master uses the same codec with
 * the maps it configured (PROTOCOL.md "PDO mapping").
 *
 * Only byte-aligned objects of 8, 16 or 32 bits are supported (what CiA 402
 * process data needs); a map with any other length is refused. Constant time
 * (at most 8 objects), no allocation.
 */
#ifndef CO_PDO_H
#define CO_PDO_H

#include <stdint.h>

#include "co_frame.h"
#include "co_od.h"

#ifdef __cplusplus
extern "C" {
#endif

#define CO_PDO_MAX_OBJECTS 8u

typedef struct {
    uint16_t index;
    uint8_t  sub;
    uint8_t  bits;      /* 8, 16 or 32 */
} co_pdo_object;

typedef struct {
    uint8_t n;          /* objects in use, 0..8 */
    co_pdo_object obj[CO_PDO_MAX_OBJECTS];
} co_pdo_map;

/* A mapping entry as stored in 0x16xx/0x1Axx: index << 16 | sub << 8 | bits. */
static inline uint32_t co_pdo_entry(uint16_t index, uint8_t sub, uint8_t bits)
{
    return ((uint32_t)index << 16) | ((uint32_t)sub << 8) | bits;
}
/* COB-ID bit 31: the PDO is not valid (disabled). */
#define CO_PDO_COBID_INVALID 0x80000000u

/* Total bytes of a map (sum of bits / 8). */
uint8_t co_pdo_map_bytes(const co_pdo_map *m);
/* Build a map from entries; returns CO_OK, or CO_E_VALUE when n > 8, an
 * object length is not 8/16/32, or the total exceeds 64 bits. */
int co_pdo_map_set(co_pdo_map *m, const uint32_t *entries, uint8_t n);
/* Decode a PDO frame with map m into raw values (zero-extended): CO_E_DLC when
 * the frame is shorter than the map (CiA 301: not processed, EMCY 0x8210),
 * else CO_OK (extra bytes ignored). */
int co_pdo_decode(const co_pdo_map *m, const co_frame *f, uint32_t values[CO_PDO_MAX_OBJECTS]);
/* Encode values into a frame with identifier id and DLC = map bytes. */
void co_pdo_encode(const co_pdo_map *m, const uint32_t values[CO_PDO_MAX_OBJECTS], uint32_t id, co_frame *f);

/* Device side: read the map of PDO parameter `map_index` (0x1600 + k or
 * 0x1A00 + k) from od. Returns CO_OK, or CO_E_VALUE when the map objects are
 * missing or invalid (m->n = 0 then). */
int co_pdo_map_from_od(const co_od *od, uint16_t map_index, co_pdo_map *m);
/* Check that every object of a map entry exists in od, is PDO-mappable, has
 * the length the entry says and the access the direction needs (rx: writable,
 * tx: readable). Returns 0 or an SDO abort code (NOT_MAPPABLE, NO_OBJECT, ...). */
uint32_t co_pdo_check_entry(const co_od *od, uint32_t entry, int rx);

#ifdef __cplusplus
}
#endif
#endif /* CO_PDO_H */
