/*
 * co_od.h -- a CANopen object dictionary held in a caller-owned array
 * (CiA 301 7.4): entries of basic data types up to 32 bits and short visible
 * strings, with access rights, PDO mappability, limits and defaults. The
 * simulator builds one from the EDS file (co_eds.h); the SDO server and the
 * PDO codec read and write it.
 *
 * Entries are sorted by (index, sub-index) (co_od_sort); a look-up is a binary
 * search, O(log n) in the number of entries (at most 16 steps for the largest
 * dictionary the array can hold), no allocation.
 *
 * Values are kept as raw little-endian bit patterns in a uint32_t (signed types
 * sign-extended into int64 by co_od_get_int); the value on the bus is the
 * low `size` bytes.
 */
#ifndef CO_OD_H
#define CO_OD_H

#include <stdint.h>

#include "co_config.h"

#ifdef __cplusplus
extern "C" {
#endif

/* CiA 301 data type indices (7.4.7.1). */
typedef enum {
    CO_T_BOOL = 0x01, CO_T_I8 = 0x02, CO_T_I16 = 0x03, CO_T_I32 = 0x04,
    CO_T_U8 = 0x05, CO_T_U16 = 0x06, CO_T_U32 = 0x07, CO_T_VSTR = 0x09
} co_type;

/* Access rights. */
#define CO_ACC_R  0x01u   /* readable */
#define CO_ACC_W  0x02u   /* writable */
#define CO_ACC_RW (CO_ACC_R | CO_ACC_W)
#define CO_ACC_CONST 0x04u /* read-only and never changes (const in the EDS) */

/* SDO abort codes (CiA 301 7.2.4.3.17) the library produces. */
#define CO_ABORT_TOGGLE        0x05030000u
#define CO_ABORT_TIMEOUT       0x05040000u
#define CO_ABORT_COMMAND       0x05040001u
#define CO_ABORT_OUT_OF_MEMORY 0x05040005u
#define CO_ABORT_UNSUPPORTED   0x06010000u
#define CO_ABORT_WRITE_ONLY    0x06010001u
#define CO_ABORT_READ_ONLY     0x06010002u
#define CO_ABORT_NO_OBJECT     0x06020000u
#define CO_ABORT_NOT_MAPPABLE  0x06040041u
#define CO_ABORT_PDO_LENGTH    0x06040042u
#define CO_ABORT_PARAM_INCOMPAT 0x06040043u
#define CO_ABORT_HW            0x06060000u
#define CO_ABORT_TYPE_LENGTH   0x06070010u
#define CO_ABORT_TOO_LONG      0x06070012u
#define CO_ABORT_TOO_SHORT     0x06070013u
#define CO_ABORT_NO_SUB        0x06090011u
#define CO_ABORT_VALUE_RANGE   0x06090030u
#define CO_ABORT_VALUE_HIGH    0x06090031u
#define CO_ABORT_VALUE_LOW     0x06090032u
#define CO_ABORT_GENERAL       0x08000000u
#define CO_ABORT_STATE         0x08000022u   /* not in the present device state */

typedef struct {
    uint16_t index;
    uint8_t  sub;
    uint8_t  type;        /* co_type */
    uint8_t  access;      /* CO_ACC_* */
    uint8_t  pdo_map;     /* 1: may be mapped into a PDO */
    uint8_t  has_low, has_high;
    int64_t  low, high;   /* limits (inclusive) in the type's numeric value */
    uint32_t value;       /* current raw value (numeric types) */
    uint32_t dflt;        /* default raw value (numeric types) */
    uint8_t  str_len;     /* VSTR: current length */
    char     str[CO_OD_STR_MAX];
    uint32_t writes;      /* successful writes since start (only goes up) */
} co_od_entry;

typedef struct {
    co_od_entry *e;       /* caller's array */
    uint16_t n;           /* entries in use */
    uint16_t cap;         /* array size */
} co_od;

/* Size in bytes of a data type's value on the bus (VSTR: 0, variable). */
uint8_t co_type_size(uint8_t type);

/* Initialise an empty dictionary over the caller's array of cap entries. */
void co_od_init(co_od *od, co_od_entry *array, uint16_t cap);
/* Sort the entries by (index, sub) (insertion sort, O(n^2), at start-up only). */
void co_od_sort(co_od *od);
/* The entry (index, sub), or NULL. O(log n). Requires a sorted dictionary. */
co_od_entry *co_od_find(const co_od *od, uint16_t index, uint8_t sub);
/* 1 if any sub-index of `index` exists. */
int co_od_has_index(const co_od *od, uint16_t index);

/* Numeric value of an entry: signed types sign-extended, unsigned as is. */
int64_t co_od_value(const co_od_entry *e);
/* Read an entry's value as a number; returns 0 for a missing entry. */
int64_t co_od_get(const co_od *od, uint16_t index, uint8_t sub);
/* Set a numeric entry from the application (no access check, range not
 * checked, raw value truncated to the type's size). Returns 0, or -1 when the
 * entry is missing or is a string. */
int co_od_set(co_od *od, uint16_t index, uint8_t sub, int64_t v);

/* Read the bytes of an entry as the bus carries them (little-endian, `size`
 * bytes; a string's current length) into buf (cap bytes). Returns 0 and *len,
 * or an SDO abort code: NO_OBJECT / NO_SUB, WRITE_ONLY, OUT_OF_MEMORY (cap too
 * small). `check_access` 0 reads whatever the access (the device itself). */
uint32_t co_od_read(const co_od *od, uint16_t index, uint8_t sub, uint8_t *buf, uint8_t cap, uint8_t *len,
                    int check_access);
/* Write `len` bytes from the bus into an entry: checks existence, access
 * (READ_ONLY), length (TYPE_LENGTH / TOO_LONG / TOO_SHORT; a string may have
 * any length up to CO_OD_STR_MAX) and limits (VALUE_HIGH / VALUE_LOW); returns
 * 0 on success (value stored, `writes` counted) or the abort code (nothing
 * stored). */
uint32_t co_od_write(co_od *od, uint16_t index, uint8_t sub, const uint8_t *buf, uint8_t len);
/* Restore every entry with index in [lo, hi] to its default. */
void co_od_reset_range(co_od *od, uint16_t lo, uint16_t hi);

#ifdef __cplusplus
}
#endif
#endif /* CO_OD_H */
