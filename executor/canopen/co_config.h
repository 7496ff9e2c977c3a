/*
 * co_config.h -- compile-time sizes of the CANopen library (executor/canopen).
 *
 * Every buffer of the library is a fixed array sized here; nothing is
 * allocated. Override a value with -D on the compiler command line; the checks
 * below refuse values the code cannot work with.
 */
#ifndef CO_CONFIG_H
#define CO_CONFIG_H

/* Largest value an SDO transfer carries (segmented), bytes: the longest visible
 * string of our object dictionaries (device name) plus margin. */
#ifndef CO_SDO_BUF
#define CO_SDO_BUF 32u
#endif
/* Nodes one master drives. */
#ifndef CO_MASTER_MAX_NODES
#define CO_MASTER_MAX_NODES 8u
#endif
/* Configuration steps (SDO write+read-back, or read-and-check) per node. */
#ifndef CO_MASTER_MAX_STEPS
#define CO_MASTER_MAX_STEPS 80u
#endif
/* Frames a transmit queue holds (co_txq). */
#ifndef CO_TXQ_LEN
#define CO_TXQ_LEN 64u
#endif
/* Visible strings held in an object dictionary entry. */
#ifndef CO_OD_STR_MAX
#define CO_OD_STR_MAX 32u
#endif

#if CO_SDO_BUF < 8u || CO_SDO_BUF > 4096u
#error "CO_SDO_BUF must be within 8..4096"
#endif
#if CO_MASTER_MAX_NODES < 1u || CO_MASTER_MAX_NODES > 127u
#error "CO_MASTER_MAX_NODES must be within 1..127"
#endif
#if CO_TXQ_LEN < 8u || (CO_TXQ_LEN & (CO_TXQ_LEN - 1u)) != 0u
#error "CO_TXQ_LEN must be a power of two, at least 8"
#endif
#if CO_OD_STR_MAX > CO_SDO_BUF
#error "CO_OD_STR_MAX must fit in CO_SDO_BUF"
#endif

#endif /* CO_CONFIG_H */
