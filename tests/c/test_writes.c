/* test_writes.c - the shared "temporary file, check, rename" helper
 * (io_out.c): outputs that are inputs, symlinks, hard links, mode, stale
 * temporaries of dead processes, a failed commit leaving the old file, and
 * allocation failures.  Ground truth: stat(2) and the bytes on disk.
 * GPL-2.0-or-later. */
#include "io_out.h"
#include "tcheck.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static char tmpdir[256];

static const char *tp(const char *name)
{
    static char buf[8][512];
    static int k;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", tmpdir, name);
    return buf[k];
}

static void put(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    if (f) {
        fputs(text, f);
        fclose(f);
    }
}

static int has(const char *path, const char *text)
{
    char buf[256] = "";
    FILE *f = fopen(path, "r");
    size_t n;
    if (!f)
        return 0;
    n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = '\0';
    fclose(f);
    return !strcmp(buf, text);
}

static int count_prefix(const char *prefix)
{
    DIR *d = opendir(tmpdir);
    struct dirent *e;
    int n = 0;
    while (d && (e = readdir(d)) != NULL)
        n += !strncmp(e->d_name, prefix, strlen(prefix));
    if (d)
        closedir(d);
    return n;
}

static pid_t dead_pid(void)
{
    pid_t p = fork();
    if (p == 0)
        _exit(0);
    waitpid(p, NULL, 0);
    return p;
}

TEST(out_replaces_only_on_commit_and_keeps_mode)
{
    trs_ctx *c;
    io_out o;
    struct stat st;
    trs_ctx_create(&c);
    put(tp("a.txt"), "old");
    chmod(tp("a.txt"), 0640);
    CHECK_EQ_INT(io_out_begin(c, "test output", tp("a.txt"), NULL, 0, &o), TRS_OK);
    put(o.tmp, "new");
    CHECK(has(tp("a.txt"), "old")); /* untouched until the commit */
    CHECK_EQ_INT(io_out_commit(c, &o, 3), TRS_OK);
    CHECK(has(tp("a.txt"), "new"));
    CHECK(stat(tp("a.txt"), &st) == 0 && (st.st_mode & 07777) == 0640);
    /* a commit that fails its check leaves the old file and no temporary */
    CHECK_EQ_INT(io_out_begin(c, "test output", tp("a.txt"), NULL, 0, &o), TRS_OK);
    put(o.tmp, "truncated");
    CHECK_EQ_INT(io_out_commit(c, &o, 1000), TRS_ERR_IO);
    CHECK(strstr(trs_ctx_errmsg(c), "a.txt") && strstr(trs_ctx_errmsg(c), "old file is kept"));
    CHECK(has(tp("a.txt"), "new"));
    /* an empty file never replaces anything */
    CHECK_EQ_INT(io_out_begin(c, "test output", tp("a.txt"), NULL, 0, &o), TRS_OK);
    put(o.tmp, "");
    CHECK_EQ_INT(io_out_commit(c, &o, -1), TRS_ERR_IO);
    CHECK(has(tp("a.txt"), "new"));
    CHECK_EQ_INT(count_prefix(".terrascene-tmp-"), 0);
    trs_ctx_destroy(c);
}

TEST(out_refuses_inputs_sidecars_and_hard_links)
{
    trs_ctx *c;
    io_out o;
    const char *inputs[2];
    trs_ctx_create(&c);
    put(tp("p.shp"), "shp");
    put(tp("p.dbf"), "dbf");
    inputs[0] = tp("p.shp");
    inputs[1] = NULL;
    CHECK_EQ_INT(io_out_begin(c, "tin output", tp("p.dbf"), inputs, 2, &o), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "p.dbf") && strstr(trs_ctx_errmsg(c), "input"));
    CHECK(io_out_collides(tp("p.shp"), tp("p.shp")));
    CHECK(!io_out_collides(tp("q.dbf"), tp("p.shp")));
    /* the same file through a symlink */
    CHECK(symlink(tp("p.shp"), tp("alias.shp")) == 0);
    CHECK(io_out_same_file(tp("alias.shp"), tp("p.shp")));
    CHECK_EQ_INT(io_out_begin(c, "tin output", tp("alias.shp"), inputs, 2, &o), TRS_ERR_INPUT);
    /* a hard-linked output is refused, both links unchanged */
    put(tp("h.txt"), "h");
    CHECK(link(tp("h.txt"), tp("h2.txt")) == 0);
    CHECK_EQ_INT(io_out_begin(c, "output", tp("h.txt"), NULL, 0, &o), TRS_ERR_IO);
    CHECK(strstr(trs_ctx_errmsg(c), "hard links") != NULL);
    CHECK(io_out_same_file(tp("h.txt"), tp("h2.txt")));
    /* a folder is refused */
    CHECK(mkdir(tp("dir.png"), 0755) == 0);
    CHECK_EQ_INT(io_out_begin(c, "output", tp("dir.png"), NULL, 0, &o), TRS_ERR_IO);
    trs_ctx_destroy(c);
}

TEST(out_writes_through_symlinks)
{
    trs_ctx *c;
    io_out o;
    struct stat st;
    char *r;
    trs_ctx_create(&c);
    CHECK(mkdir(tp("real"), 0755) == 0);
    put(tp("real/t.obj"), "old");
    CHECK(symlink("real/t.obj", tp("l1.obj")) == 0); /* relative */
    CHECK(symlink(tp("l1.obj"), tp("l2.obj")) == 0); /* a chain */
    r = io_out_resolve(tp("l2.obj"));
    CHECK(r && io_out_same_file(r, tp("real/t.obj")));
    trs_mfree(r);
    CHECK_EQ_INT(io_out_begin(c, "output", tp("l2.obj"), NULL, 0, &o), TRS_OK);
    put(o.tmp, "new");
    CHECK_EQ_INT(io_out_commit(c, &o, -1), TRS_OK);
    CHECK(lstat(tp("l2.obj"), &st) == 0 && S_ISLNK(st.st_mode));
    CHECK(lstat(tp("l1.obj"), &st) == 0 && S_ISLNK(st.st_mode));
    CHECK(has(tp("real/t.obj"), "new"));
    /* a dangling link: the file it names is created */
    CHECK(symlink("real/new.obj", tp("dangle.obj")) == 0);
    CHECK_EQ_INT(io_out_begin(c, "output", tp("dangle.obj"), NULL, 0, &o), TRS_OK);
    put(o.tmp, "made");
    CHECK_EQ_INT(io_out_commit(c, &o, -1), TRS_OK);
    CHECK(has(tp("real/new.obj"), "made"));
    trs_ctx_destroy(c);
}

TEST(out_cleans_stale_temporaries_of_dead_processes_only)
{
    char name[128];
    long dead = (long)dead_pid();
    snprintf(name, sizeof name, ".terrascene-tmp-%ld-1-x.png", dead);
    put(tp(name), "stale");
    snprintf(name, sizeof name, ".terrascene-write-%ld-abcdef", dead);
    CHECK(mkdir(tp(name), 0700) == 0);
    snprintf(name, sizeof name, ".terrascene-write-%ld-abcdef/p.shp", dead);
    put(tp(name), "copy");
    snprintf(name, sizeof name, ".terrascene-tmp-%ld-1-live.png", (long)getppid());
    put(tp(name), "live");
    io_out_clean_stale(tmpdir);
    CHECK_EQ_INT(count_prefix(".terrascene-write-"), 0);
    CHECK_EQ_INT(count_prefix(".terrascene-tmp-"), 1);
    CHECK(has(tp(name), "live"));
    unlink(tp(name));
}

TEST(out_allocation_failures)
{
    trs_ctx *c;
    io_out o;
    int k, st;
    trs_ctx_create(&c);
    put(tp("al.txt"), "old");
    for (k = 0; k < 8; k++) {
        trs_debug_fail_alloc_after(k);
        st = io_out_begin(c, "output", tp("al.txt"), NULL, 0, &o);
        trs_debug_fail_alloc_after(-1);
        if (st == TRS_OK) {
            put(o.tmp, "new");
            CHECK_EQ_INT(io_out_commit(c, &o, -1), TRS_OK);
            break;
        }
        CHECK_EQ_INT(st, TRS_ERR_NOMEM);
        CHECK(has(tp("al.txt"), "old"));
    }
    CHECK(has(tp("al.txt"), "new"));
    CHECK_EQ_INT(count_prefix(".terrascene-tmp-"), 0);
    trs_ctx_destroy(c);
}

static void rm_rf(const char *dir)
{
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0)
        fprintf(stderr, "could not remove %s\n", dir);
}

int main(void)
{
    int rc;
    const char *base = getenv("TMPDIR");
    snprintf(tmpdir, sizeof tmpdir, "%s/terrascene-test-writes-XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(tmpdir)) {
        perror("mkdtemp");
        return 1;
    }
    RUN(out_replaces_only_on_commit_and_keeps_mode);
    RUN(out_refuses_inputs_sidecars_and_hard_links);
    RUN(out_writes_through_symlinks);
    RUN(out_cleans_stale_temporaries_of_dead_processes_only);
    RUN(out_allocation_failures);
    rc = tcheck_summary("writes");
    rm_rf(tmpdir);
    return rc;
}
