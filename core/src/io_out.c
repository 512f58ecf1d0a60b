/* io_out.c - write to a temporary file beside the target, check, rename
 * (rules in io_out.h).  Plain POSIX; no foreign headers.
 * GPL-2.0-or-later. */
#include "io_out.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/** Longest tail of the target's name kept in a temporary name (keeps the
 *  extension and stays under NAME_MAX). */
#define IO_OUT_NAME_TAIL 120
/** Symlinks followed before giving up (ELOOP). */
#define IO_OUT_MAX_LINKS 40

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = trs_malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

static char *dir_of(const char *p)
{
    const char *s = strrchr(p, '/');
    char *d;
    size_t n;
    if (!s)
        return dup_str(".");
    n = s == p ? 1 : (size_t)(s - p);
    d = trs_malloc(n + 1);
    if (d) {
        memcpy(d, p, n);
        d[n] = '\0';
    }
    return d;
}

static const char *base_of(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

char *io_out_resolve(const char *path)
{
    char *cur = dup_str(path);
    int hops;
    for (hops = 0; cur && hops < IO_OUT_MAX_LINKS; hops++) {
        struct stat st;
        char buf[PATH_MAX];
        ssize_t k;
        char *next, *d;
        size_t dl, kl;
        if (lstat(cur, &st) != 0 || !S_ISLNK(st.st_mode))
            return cur;
        k = readlink(cur, buf, sizeof buf - 1);
        if (k < 0) {
            trs_mfree(cur);
            return NULL;
        }
        buf[k] = '\0';
        if (buf[0] == '/') {
            next = dup_str(buf);
        } else {
            d = dir_of(cur);
            if (!d) {
                trs_mfree(cur);
                return NULL;
            }
            dl = strlen(d);
            kl = (size_t)k;
            next = trs_malloc(dl + kl + 2);
            if (next) {
                memcpy(next, d, dl);
                next[dl] = '/';
                memcpy(next + dl + 1, buf, kl + 1);
            }
            trs_mfree(d);
        }
        trs_mfree(cur);
        cur = next;
    }
    if (cur) {
        trs_mfree(cur);
        errno = ELOOP;
    }
    return NULL;
}

int io_out_same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    if (!a || !b || stat(a, &sa) != 0 || stat(b, &sb) != 0)
        return 0;
    return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

int io_out_collides(const char *out, const char *in)
{
    static const char *const side[] = {".shp", ".shx", ".dbf", ".prj", ".cpg", ".qix", ".sbn", ".sbx", NULL};
    const char *dot, *sl;
    size_t stem, i;
    char buf[PATH_MAX];
    if (io_out_same_file(out, in))
        return 1;
    dot = strrchr(in, '.');
    sl = strrchr(in, '/');
    if (!dot || (sl && dot < sl))
        return 0;
    stem = (size_t)(dot - in);
    if (stem + 5 > sizeof buf)
        return 0;
    memcpy(buf, in, stem);
    for (i = 0; side[i]; i++) {
        memcpy(buf + stem, side[i], 5);
        if (io_out_same_file(out, buf))
            return 1;
    }
    return 0;
}

int io_out_fsync_dir(const char *dir)
{
    int fd = open(dir, O_RDONLY), rc;
    if (fd < 0)
        return -1;
    rc = fsync(fd);
    if (rc != 0 && (errno == EINVAL || errno == EROFS))
        rc = 0; /* folders that cannot be synced (some file systems) */
    close(fd);
    return rc;
}

/* The pid in ".terrascene-<kind>-<pid>-...", or 0 when the name has none. */
static long name_pid(const char *rest)
{
    char *end;
    long v;
    if (*rest < '0' || *rest > '9')
        return 0;
    v = strtol(rest, &end, 10);
    return (*end == '-' && v > 0) ? v : 0;
}

static int pid_dead(long pid)
{
    return kill((pid_t)pid, 0) != 0 && errno == ESRCH;
}

static void remove_folder(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    size_t dl = strlen(dir);
    if (d) {
        while ((e = readdir(d)) != NULL) {
            char *p;
            size_t nl;
            if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
                continue;
            nl = strlen(e->d_name);
            p = trs_malloc(dl + nl + 2);
            if (p) {
                memcpy(p, dir, dl);
                p[dl] = '/';
                memcpy(p + dl + 1, e->d_name, nl + 1);
                unlink(p);
                trs_mfree(p);
            }
        }
        closedir(d);
    }
    rmdir(dir);
}

void io_out_clean_stale(const char *dir)
{
    static const char tmp_pfx[] = ".terrascene-tmp-", wr_pfx[] = ".terrascene-write-";
    DIR *d = opendir(dir);
    struct dirent *e;
    size_t dl = strlen(dir);
    if (!d)
        return;
    while ((e = readdir(d)) != NULL) {
        int is_tmp = !strncmp(e->d_name, tmp_pfx, sizeof tmp_pfx - 1);
        int is_wr = !strncmp(e->d_name, wr_pfx, sizeof wr_pfx - 1);
        const char *rest;
        long pid;
        size_t nl;
        char *p;
        struct stat st;
        int stale;
        if (!is_tmp && !is_wr)
            continue;
        rest = e->d_name + (is_tmp ? sizeof tmp_pfx - 1 : sizeof wr_pfx - 1);
        pid = name_pid(rest);
        nl = strlen(e->d_name);
        p = trs_malloc(dl + nl + 2);
        if (!p)
            break;
        memcpy(p, dir, dl);
        p[dl] = '/';
        memcpy(p + dl + 1, e->d_name, nl + 1);
        if (lstat(p, &st) != 0 || st.st_uid != geteuid()) {
            trs_mfree(p);
            continue; /* only our own user's leftovers */
        }
        if (pid)
            stale = pid != (long)getpid() && pid_dead(pid);
        else
            stale = is_wr && time(NULL) - st.st_mtime > IO_OUT_STALE_LEGACY_S;
        if (stale) {
            if (S_ISDIR(st.st_mode))
                remove_folder(p);
            else if (S_ISREG(st.st_mode))
                unlink(p);
        }
        trs_mfree(p);
    }
    closedir(d);
}

int io_out_begin(trs_ctx *ctx, const char *what, const char *path, const char *const *inputs,
                 size_t ninputs, io_out *o)
{
    static unsigned long counter;
    struct stat st;
    char *dir = NULL;
    size_t i, dl, bl;
    const char *base;
    char head[64];

    memset(o, 0, sizeof *o);
    o->what = what;
    if (!path || !*path)
        return trs_err(ctx, TRS_ERR_MISUSE, "%s: no output path", what);
    for (i = 0; inputs && i < ninputs; i++)
        if (inputs[i] && io_out_collides(path, inputs[i]))
            return trs_err(ctx, TRS_ERR_INPUT,
                           "%s '%s' is the input '%s' (or one of its files): refusing to "
                           "overwrite an input; choose another output path",
                           what, path, inputs[i]);
    o->target = io_out_resolve(path);
    if (!o->target)
        return errno == ELOOP ? trs_err(ctx, TRS_ERR_IO, "%s '%s': too many symbolic links", what, path)
                              : trs_err(ctx, TRS_ERR_NOMEM, "%s '%s': out of memory", what, path);
    if (stat(o->target, &st) == 0) {
        if (S_ISDIR(st.st_mode)) {
            io_out_abort(o);
            return trs_err(ctx, TRS_ERR_IO, "%s '%s' is a folder", what, path);
        }
        if (!S_ISREG(st.st_mode)) {
            io_out_abort(o);
            return trs_err(ctx, TRS_ERR_IO, "%s '%s' is not a regular file", what, path);
        }
        if (st.st_nlink > 1) {
            io_out_abort(o);
            return trs_err(ctx, TRS_ERR_IO,
                           "%s '%s' has %lu hard links; replacing it would break them: remove "
                           "the other links or choose another output path",
                           what, path, (unsigned long)st.st_nlink);
        }
        o->had_old = 1;
        o->mode = (unsigned)(st.st_mode & 07777);
        o->uid = st.st_uid;
        o->gid = st.st_gid;
    } else if (errno != ENOENT) {
        int e = errno;
        io_out_abort(o);
        return trs_err(ctx, TRS_ERR_IO, "%s '%s': %s", what, path, strerror(e));
    }
    dir = dir_of(o->target);
    if (!dir) {
        io_out_abort(o);
        return trs_err(ctx, TRS_ERR_NOMEM, "%s: out of memory", what);
    }
    io_out_clean_stale(dir);
    base = base_of(o->target);
    bl = strlen(base);
    if (bl > IO_OUT_NAME_TAIL) {
        base += bl - IO_OUT_NAME_TAIL;
        bl = IO_OUT_NAME_TAIL;
    }
    dl = strlen(dir);
    for (;;) {
        int hl = snprintf(head, sizeof head, ".terrascene-tmp-%ld-%lu-", (long)getpid(), ++counter);
        o->tmp = trs_malloc(dl + (size_t)hl + bl + 2);
        if (!o->tmp) {
            trs_mfree(dir);
            io_out_abort(o);
            return trs_err(ctx, TRS_ERR_NOMEM, "%s: out of memory", what);
        }
        memcpy(o->tmp, dir, dl);
        o->tmp[dl] = '/';
        memcpy(o->tmp + dl + 1, head, (size_t)hl);
        memcpy(o->tmp + dl + 1 + hl, base, bl + 1);
        if (lstat(o->tmp, &st) != 0)
            break;
        trs_mfree(o->tmp);
        o->tmp = NULL;
    }
    /* can we create a file there at all? (a clear message before the work) */
    {
        int fd = open(o->tmp, O_WRONLY | O_CREAT | O_EXCL, 0600);
        if (fd < 0) {
            int e = errno;
            trs_err(ctx, TRS_ERR_IO, "%s '%s': cannot create a file in '%s': %s", what, path, dir,
                    strerror(e));
            trs_mfree(dir);
            trs_mfree(o->tmp);
            o->tmp = NULL;
            io_out_abort(o);
            return TRS_ERR_IO;
        }
        close(fd);
        unlink(o->tmp);
    }
    trs_mfree(dir);
    return TRS_OK;
}

void io_out_abort(io_out *o)
{
    if (!o)
        return;
    if (o->tmp)
        unlink(o->tmp);
    trs_mfree(o->tmp);
    trs_mfree(o->target);
    o->tmp = o->target = NULL;
}

int io_out_commit(trs_ctx *ctx, io_out *o, long long expect_size)
{
    struct stat st;
    int fd, rc = TRS_OK;
    char *dir;
    const char *what = o->what ? o->what : "output";

    fd = open(o->tmp, O_RDONLY);
    if (fd < 0) {
        rc = trs_err(ctx, TRS_ERR_IO, "%s '%s': the written file is missing: %s", what, o->target,
                     strerror(errno));
        goto fail;
    }
    if (fsync(fd) != 0) {
        rc = trs_err(ctx, TRS_ERR_IO, "%s '%s': writing failed (fsync: %s); the old file is kept",
                     what, o->target, strerror(errno));
        close(fd);
        goto fail;
    }
    if (fstat(fd, &st) != 0 || st.st_size == 0 || (expect_size >= 0 && st.st_size != expect_size)) {
        rc = trs_err(ctx, TRS_ERR_IO,
                     "%s '%s': the written file has %lld bytes, expected %s%lld; the old file is "
                     "kept",
                     what, o->target, (long long)st.st_size, expect_size >= 0 ? "" : "more than ",
                     expect_size >= 0 ? expect_size : 0LL);
        close(fd);
        goto fail;
    }
    if (o->had_old) {
        if ((st.st_uid != o->uid || st.st_gid != o->gid) && fchown(fd, o->uid, o->gid) != 0) {
            rc = trs_err(ctx, TRS_ERR_IO,
                         "%s '%s': cannot keep its owner %lu:%lu (%s); the old file is kept", what,
                         o->target, (unsigned long)o->uid, (unsigned long)o->gid, strerror(errno));
            close(fd);
            goto fail;
        }
        if (fchmod(fd, (mode_t)o->mode) != 0) {
            rc = trs_err(ctx, TRS_ERR_IO, "%s '%s': cannot keep its mode %04o (%s); the old file is kept",
                         what, o->target, o->mode, strerror(errno));
            close(fd);
            goto fail;
        }
    }
    close(fd);
    if (rename(o->tmp, o->target) != 0) {
        rc = trs_err(ctx, TRS_ERR_IO, "%s '%s': cannot replace it: %s; the old file is kept", what,
                     o->target, strerror(errno));
        goto fail;
    }
    dir = dir_of(o->target);
    if (dir && io_out_fsync_dir(dir) != 0)
        rc = trs_err(ctx, TRS_ERR_IO, "%s '%s' was replaced, but syncing its folder failed: %s", what,
                     o->target, strerror(errno));
    trs_mfree(dir);
    trs_mfree(o->tmp);
    o->tmp = NULL;
    io_out_abort(o);
    return rc;
fail:
    io_out_abort(o);
    return rc;
}
