/*
 * co_eds.h -- build an object dictionary from the text of an EDS file
 * (CiA 306 "electronic data sheet", INI syntax): every [XXXX] section of
 * ObjectType 0x7 (VAR) and every [XXXXsubY] section becomes an entry with its
 * DataType, AccessType (ro, wo, rw, rww, rwr, const), DefaultValue (decimal,
 * 0x hex, or $NODEID+N), LowLimit/HighLimit and PDOMapping. ARRAY and RECORD
 * headers ([XXXX] with ObjectType 0x8/0x9) only group their sub-indices.
 *
 * Portable: parses a buffer the caller read; no allocation, no stdio. Linear
 * in the text length. The simulator loads executor/protocol/vsa_drive.eds
 * through it; python-canopen loads the same file in the tests.
 */
#ifndef CO_EDS_H
#define CO_EDS_H

#include <stddef.h>
#include <stdint.h>

#include "co_od.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Parse `text` (len bytes) into od (initialised, empty) for node id `node`
 * ($NODEID). Returns 0 with od sorted, or -1 with a message naming the line
 * and the problem in err (errlen bytes): a data type we do not support, a
 * value that does not parse or does not fit its type, a duplicate entry, more
 * entries than od's array holds. */
int co_eds_parse(const char *text, size_t len, uint8_t node, co_od *od, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif /* CO_EDS_H */
