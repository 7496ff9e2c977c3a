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

/* Write `len` bytes to `path` atomically, so that a reader opening `path` by
 * name, and the file system after a crash or a power loss, has either the old
 * file or the new one, complete, and never anything else:
 *   1. open the directory and take flock(LOCK_EX) on it (writers of one
 *      directory take turns; the kernel drops the lock when a writer dies);
 *      under the lock, remove DIR/.NAME.tmp.* left by writers that died;
 *   2. create DIR/.NAME.tmp.XXXXXX with O_CREAT|O_EXCL|O_NOFOLLOW, mode 0644
 *      less the umask (a fresh file: never an existing one, never through a
 *      symbolic link; hidden, and never the target's name);
 *   3. write all of `buf`, fsync the file, close it;
 *   4. rename it over `path` (atomic: the name points at the old inode or the
 *      new one; a reader that already has the old one open keeps reading it);
 *   5. fsync the directory, so that the new name is on disk before returning.
 * Power loss: step 3's fsync puts the new data on disk before step 4 can make
 * the name point at it, so a crash at any point leaves the old file, or the new
 * complete one, under `path`; a leftover temporary file may hold a prefix of
 * the new bytes (or, after a power loss, garbage) and is removed by the next
 * write of the same `path`.
 * Returns 0 when installed and durable; -1 with errno when nothing was
 * installed (`path` untouched, the temporary file removed); 1 with errno when
 * `path` has been replaced but the directory fsync failed (the new name may
 * not survive a power loss; the file under it is complete either way).
 * O(len + entries in the directory). */
int vsa_file_write_atomic(const char *path, const void *buf, size_t len);

#ifdef __cplusplus
}
#endif
#endif /* VSA_FILE_UTIL_H */
