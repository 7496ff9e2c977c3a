/* file_util.c -- see file_util.h. */
#include "file_util.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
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

int vsa_file_write_atomic(const char *path, const void *buf, size_t len)
{
    size_t pl = strlen(path);
    char *tmp = malloc(pl + 32), *dcopy = strdup(path);
    if (!tmp || !dcopy) {
        free(tmp);
        free(dcopy);
        errno = ENOMEM;
        return -1;
    }
    snprintf(tmp, pl + 32, "%s.tmp.%ld", path, (long)getpid());
    int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    int e = 0;
    if (fd < 0) {
        e = errno;
        goto fail;
    }
    const uint8_t *p = buf;
    size_t off = 0;
    while (off < len) {
        ssize_t w = write(fd, p + off, len - off);
        if (w < 0) {
            if (errno == EINTR) continue;
            e = errno;
            close(fd);
            goto fail_unlink;
        }
        off += (size_t)w;
    }
    if (fsync(fd) != 0) {
        e = errno;
        close(fd);
        goto fail_unlink;
    }
    if (close(fd) != 0) {
        e = errno;
        goto fail_unlink;
    }
    if (rename(tmp, path) != 0) {
        e = errno;
        goto fail_unlink;
    }
    int dfd = open(dirname(dcopy), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) {
        if (fsync(dfd) != 0) e = errno;
        close(dfd);
    }
    free(tmp);
    free(dcopy);
    if (e) {
        errno = e;
        return -1;
    }
    return 0;
fail_unlink:
    unlink(tmp);
fail:
    free(tmp);
    free(dcopy);
    errno = e;
    return -1;
}
