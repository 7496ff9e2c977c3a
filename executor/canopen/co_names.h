/*
 * co_names.h -- names for what the bus carries, for logs and the LCM state:
 * NMT states, EMCY error codes (CiA 301 table 21, CiA 402-2 annex: the value of
 * 0x603F), the error register 0x1001 bits, SDO abort codes (CiA 301 table 22),
 * the objects the executor configures.
 * Static strings, never NULL; constant time (a fixed table scan).
 */
#ifndef CO_NAMES_H
#define CO_NAMES_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* "PRE-OPERATIONAL", "OPERATIONAL", "STOPPED", "BOOT-UP"; "UNKNOWN" otherwise. */
const char *co_nmt_state_name(uint8_t state);
/* The name of an error code: the exact code when listed, else its class
 * ("CURRENT", "VOLTAGE", "TEMPERATURE", ...), e.g. 0x8611 "FOLLOWING_ERROR",
 * 0x4210 "TEMPERATURE_DEVICE", 0x0000 "NO_ERROR". */
const char *co_emcy_name(uint16_t code);
/* The error register bits as a '|'-list into buf (n bytes): "GENERIC|CURRENT|...";
 * "NONE" for 0. Returns buf. */
const char *co_errreg_names(uint8_t reg, char *buf, unsigned n);
/* The abort code's meaning, e.g. 0x06090030 "value range of parameter exceeded";
 * "unknown abort code" otherwise. */
const char *co_abort_name(uint32_t code);
/* The name of a communication or CiA 402 object the executor uses, e.g. 0x6065
 * "following error window" (axis 2's objects at +0x800 named as axis 1's);
 * "object" otherwise. */
const char *co_object_name(uint16_t index);

#ifdef __cplusplus
}
#endif
#endif /* CO_NAMES_H */
