/*
 * file_util.h -- small host file helpers shared by the writer and vsatable.
 * Host only (POSIX). Reentrant.
 */
#ifndef VSA_FILE_UTIL_H
#define VSA_FILE_UTIL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Read a whole file into a malloc'd buffer (*buf, free with free()), at most
 * max_len bytes (a longer file fails with EFBIG). Returns 0, or -1 with errno. */
int vsa_file_read(const char *path, uint8_t **buf, size_t *len, size_t max_len);

/* Write `len` bytes to `path` atomically: a temporary file in the same
 * directory, fsync, rename over path, fsync of the directory. Readers see either
 * the old or the new complete file, also across a crash. Returns 0, or -1 with
 * errno (the temporary file is removed). */
int vsa_file_write_atomic(const char *path, const void *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif /* VSA_FILE_UTIL_H */
