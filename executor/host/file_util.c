/* file_util.c -- see file_util.h. */
#include "file_util.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

int vsa_file_read(const char *path, uint8_t **buf, size_t *len, size_t max_len)
{
    *buf = NULL;
    *len = 0;
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) return -1;
    size_t cap = 4096, n = 0;
    uint8_t *b = malloc(cap);
    if (!b) {
        close(fd);
        errno = ENOMEM;
        return -1;
    }
    for (;;) {
        if (n == cap) {
            if (cap > max_len) {
                free(b);
                close(fd);
                errno = EFBIG;
                return -1;
            }
            uint8_t *nb = realloc(b, cap * 2);
            if (!nb) {
                free(b);
                close(fd);
                errno = ENOMEM;
                return -1;
            }
            b = nb;
            cap *= 2;
        }
        ssize_t r = read(fd, b + n, cap - n);
        if (r < 0) {
            if (errno == EINTR) continue;
            int e = errno;
            free(b);
            close(fd);
            errno = e;
            return -1;
        }
        if (r == 0) break;
        n += (size_t)r;
    }
    close(fd);
    if (n > max_len) {
        free(b);
        errno = EFBIG;
        return -1;
    }
    *buf = b;
    *len = n;
    return 0;
}

/* The temporary file of an atomic write of DIR/BASE is DIR/.BASE.tmp.XXXXXX:
 * hidden, never the target's name, and never matched by a glob like *.bin. */
#define TMP_INFIX ".tmp."
#define TMP_SUFFIX_LEN 6

static int is_temp_of(const char *name, const char *base)
{
    size_t bl = strlen(base), il = strlen(TMP_INFIX);
    return name[0] == '.' && !strncmp(name + 1, base, bl) && !strncmp(name + 1 + bl, TMP_INFIX, il) &&
           strlen(name + 1 + bl + il) == TMP_SUFFIX_LEN;
}

/* Remove the temporary files of writers of BASE that died (killed, crashed, or
 * a power loss) before renaming theirs. Call only with the directory lock held:
 * every live writer holds it from creating its temporary file until it is
 * renamed or removed, so any temporary file seen under the lock is stale. Best
 * effort: a failure leaves the file, which no reader ever opens by that name. */
static void remove_stale_temps(int dfd, const char *base)
{
    int fd = openat(dfd, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) return;
    DIR *d = fdopendir(fd);
    if (!d) {
        close(fd);
        return;
    }
    struct dirent *de;
    while ((de = readdir(d)) != NULL)
        if (is_temp_of(de->d_name, base)) unlinkat(dfd, de->d_name, 0);
    closedir(d);
}

/* Create DIR/.BASE.tmp.XXXXXX exclusively (O_EXCL: never an existing file, never
 * through a symbolic link), mode 0644 less the umask. Returns the fd, or -1. */
static int create_temp(int dfd, const char *base, char *tmp, size_t tmplen)
{
    static const char digits[] = "0123456789abcdefghijklmnopqrstuvwxyz";
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    uint64_t x = (uint64_t)ts.tv_nsec ^ ((uint64_t)ts.tv_sec << 30) ^ ((uint64_t)getpid() << 42);
    for (int attempt = 0; attempt < 100; attempt++) {
        x += 0x9e3779b97f4a7c15ull; /* splitmix64 */
        uint64_t z = x;
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
        z ^= z >> 31;
        char suffix[TMP_SUFFIX_LEN + 1];
        for (int i = 0; i < TMP_SUFFIX_LEN; i++, z /= 36) suffix[i] = digits[z % 36];
        suffix[TMP_SUFFIX_LEN] = '\0';
        if ((size_t)snprintf(tmp, tmplen, ".%s" TMP_INFIX "%s", base, suffix) >= tmplen) {
            errno = ENAMETOOLONG;
            return -1;
        }
        int fd = openat(dfd, tmp, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
        if (fd >= 0 || errno != EEXIST) return fd;
    }
    errno = EEXIST;
    return -1;
}

static int write_all(int fd, const void *buf, size_t len)
{
    const uint8_t *p = buf;
    size_t off = 0;
    while (off < len) {
        ssize_t w = write(fd, p + off, len - off);
        if (w < 0 && errno == EINTR) continue;
        if (w < 0) return -1;
        if (w == 0) {
            errno = EIO;
            return -1;
        }
        off += (size_t)w;
    }
    return 0;
}

int vsa_file_write_atomic(const char *path, const void *buf, size_t len)
{
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    if (!*base || !strcmp(base, ".") || !strcmp(base, "..")) {
        errno = EISDIR;
        return -1;
    }
    char dir[PATH_MAX], tmp[NAME_MAX + 1];
    size_t dl = slash ? (size_t)(slash - path) : 0;
    if (slash && dl == 0) dl = 1; /* "/NAME": the root directory */
    if (dl >= sizeof dir) {
        errno = ENAMETOOLONG;
        return -1;
    }
    if (slash) {
        memcpy(dir, path, dl);
        dir[dl] = '\0';
    } else {
        strcpy(dir, ".");
    }
    int dfd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd < 0) return -1;
    /* The lock serialises writers of one directory and is released by the
     * kernel when this process ends, however it ends. A file system without
     * flock on directories only loses the clean-up of stale temporary files. */
    int locked;
    do locked = flock(dfd, LOCK_EX) == 0;
    while (!locked && errno == EINTR);
    if (locked) remove_stale_temps(dfd, base);
    int e = 0, fd = create_temp(dfd, base, tmp, sizeof tmp);
    if (fd < 0) {
        e = errno;
        close(dfd);
        errno = e;
        return -1;
    }
    if (write_all(fd, buf, len) != 0 || fsync(fd) != 0) {
        e = errno;
        close(fd);
        goto fail_unlink;
    }
    if (close(fd) != 0 || renameat(dfd, tmp, dfd, base) != 0) {
        e = errno;
        goto fail_unlink;
    }
    /* Installed. The directory fsync makes the new name itself durable before
     * the caller is told so; without it a power loss could bring the old name
     * back (never a partial file: the data was on disk before the rename). */
    int rc = 0;
    if (fsync(dfd) != 0) {
        e = errno;
        rc = 1;
    }
    close(dfd);
    errno = e;
    return rc;
fail_unlink:
    unlinkat(dfd, tmp, 0);
    close(dfd);
    errno = e;
    return -1;
}
