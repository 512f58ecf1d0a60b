/* test_gdal_lazy.c - gdal_lazy.c, the GDAL / PROJ loader.
 *
 * The loader runs once per process (pthread_once), so each case runs in a
 * child process of its own.  The expectations are independent of the
 * loader: this binary links libgdal and libproj itself, so every table
 * entry must be the address the link-time symbol has; a SONAME that does
 * not exist must give dlerror's own words; and an entry reached while its
 * library cannot be loaded must return zero / NULL / PROJ's error
 * coordinate instead of crashing.
 * GPL-2.0-or-later. */
#define IO_LAZY_NO_REDIRECT 1 /* the real GDAL / PROJ names, to compare with the table */
#include "gdal_lazy.h"
#include "tcheck.h"

#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

/* Runs @p fn in a child process; its exit status is whether its checks passed. */
static int in_child(void (*fn)(void))
{
    pid_t pid;
    int status = 0;
    fflush(NULL);
    pid = fork();
    if (pid == 0) {
        tcheck_failed_ = 0;
        fn();
        fflush(NULL);
        _exit(tcheck_failed_ ? 1 : 0);
    }
    if (pid < 0 || waitpid(pid, &status, 0) != pid)
        return -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

static void child_tables_match_the_linked_libraries(void)
{
    trs_ctx *ctx = NULL;
    const io_gdal_table *g;
    const io_proj_table *p;
    size_t bad = 0;
    unsetenv("TRS_GDAL_SONAME");
    unsetenv("TRS_PROJ_SONAME");
    CHECK(trs_ctx_create(&ctx) == TRS_OK);
    CHECK(atomic_load(&io_gdal_loaded) == NULL); /* nothing loaded before the first check */
    CHECK_EQ_INT(io_gdal_need(ctx, "test"), TRS_OK);
    CHECK_EQ_INT(io_proj_need(ctx, "test"), TRS_OK);
    g = io_gdal_fns();
    p = io_proj_fns();
    CHECK(g == atomic_load(&io_gdal_loaded) && p == atomic_load(&io_proj_loaded));
#define SAME_G(name, kind) bad += g->name != &name;
#define SAME_P(name, kind) bad += p->name != &name;
    IO_GDAL_FUNCS(SAME_G)
    IO_PROJ_FUNCS(SAME_P)
#undef SAME_G
#undef SAME_P
    CHECK_EQ_INT(bad, 0);
    /* and a call through the table is GDAL's own */
    CHECK_EQ_INT(g->GDALGetDriverCount(), GDALGetDriverCount());
    CHECK_NEAR(p->proj_torad(180.0), TRS_PI, 1e-15);
    trs_ctx_destroy(ctx);
}

TEST(lazy_tables_match_the_linked_libraries) { CHECK_EQ_INT(in_child(child_tables_match_the_linked_libraries), 0); }

static void child_missing_libraries(void)
{
    trs_ctx *ctx = NULL;
    const io_gdal_table *g;
    const io_proj_table *p;
    PJ_COORD c;
    const char *m;
    setenv("TRS_GDAL_SONAME", "libgdal.so.999", 1);
    setenv("TRS_PROJ_SONAME", "libproj-not-here.so", 1);
    CHECK(trs_ctx_create(&ctx) == TRS_OK);
    CHECK_EQ_INT(io_gdal_need(ctx, "reading parcels '%s'", "a.gpkg"), TRS_ERR_IO);
    m = trs_ctx_errmsg(ctx);
    CHECK_MSG(!strncmp(m, "reading parcels 'a.gpkg': GDAL could not be loaded (libgdal.so.999: cannot open shared "
                          "object file",
                       strlen("reading parcels 'a.gpkg': GDAL could not be loaded (libgdal.so.999: cannot open "
                              "shared object file")),
              "%s", m);
    /* the same answer the second time (loaded once per process, tried once) */
    CHECK_EQ_INT(io_gdal_need(ctx, "tin '%s'", "t.gpkg"), TRS_ERR_IO);
    CHECK(strstr(trs_ctx_errmsg(ctx), "tin 't.gpkg': GDAL could not be loaded (libgdal.so.999") != NULL);
    CHECK_EQ_INT(io_proj_need(ctx, "CRS '%s'", "EPSG:4326"), TRS_ERR_IO);
    m = trs_ctx_errmsg(ctx);
    CHECK_MSG(strstr(m, "CRS 'EPSG:4326': PROJ could not be loaded (libproj-not-here.so: cannot open") != NULL,
              "%s", m);
    /* an entry reached anyway (a bug) fails safe: zero, NULL, error values */
    g = io_gdal_fns();
    p = io_proj_fns();
    CHECK(atomic_load(&io_gdal_loaded) == NULL && atomic_load(&io_proj_loaded) == NULL);
    CHECK_EQ_INT(g->GDALGetDriverCount(), 0);
    CHECK(g->GDALOpenEx("a.gpkg", GDAL_OF_VECTOR, NULL, NULL, NULL) == NULL);
    CHECK(g->GDALGetDriverByName("GPKG") == NULL);
    CHECK(g->OGR_G_GetX(NULL, 0) == 0.0);
    CHECK(g->OGR_F_GetFieldAsDouble(NULL, 3) == 0.0);
    g->CPLErrorReset();
    g->VSIFree(NULL);
    CHECK(p->proj_context_create() == NULL);
    CHECK(p->proj_create(NULL, "EPSG:4326") == NULL);
    c = p->proj_coord(1, 2, 3, 4);
    CHECK(c.v[0] == HUGE_VAL && c.v[3] == HUGE_VAL);
    c = p->proj_trans(NULL, PJ_FWD, c);
    CHECK(c.v[0] == HUGE_VAL && c.v[1] == HUGE_VAL);
    CHECK(p->proj_factors(NULL, c).meridional_scale == 0.0);
    CHECK(p->proj_torad(180.0) == 0.0);
    trs_ctx_destroy(ctx);
}

TEST(missing_libraries_are_named_and_entries_fail_safe) { CHECK_EQ_INT(in_child(child_missing_libraries), 0); }

/* A library that loads but is not GDAL: the first missing function is named. */
static void child_wrong_library(void)
{
    trs_ctx *ctx = NULL;
    const char *m;
    setenv("TRS_GDAL_SONAME", "libz.so.1", 1);
    CHECK(trs_ctx_create(&ctx) == TRS_OK);
    CHECK_EQ_INT(io_gdal_need(ctx, "x"), TRS_ERR_IO);
    m = trs_ctx_errmsg(ctx);
    CHECK_MSG(strstr(m, "x: GDAL could not be loaded (libz.so.1 has no ") && strstr(m, "undefined symbol"), "%s", m);
    CHECK(io_gdal_fns()->GDALOpenEx("a", 0, NULL, NULL, NULL) == NULL); /* the stubs, not libz */
    trs_ctx_destroy(ctx);
}

TEST(a_library_that_is_not_gdal_is_named) { CHECK_EQ_INT(in_child(child_wrong_library), 0); }

#define N_THREADS 8
static pthread_barrier_t start_line;
static const void *seen[N_THREADS][2];
static int status_of[N_THREADS];

static void *first_use(void *arg)
{
    int k = (int)(intptr_t)arg;
    trs_ctx *ctx = NULL;
    if (trs_ctx_create(&ctx) != TRS_OK) {
        status_of[k] = -1;
        return NULL;
    }
    pthread_barrier_wait(&start_line);
    status_of[k] = io_gdal_need(ctx, "t%d", k) | io_proj_need(ctx, "t%d", k);
    seen[k][0] = atomic_load(&io_gdal_loaded);
    seen[k][1] = atomic_load(&io_proj_loaded);
    trs_ctx_destroy(ctx);
    return NULL;
}

static void child_concurrent_first_use(void)
{
    pthread_t th[N_THREADS];
    int k;
    unsetenv("TRS_GDAL_SONAME");
    unsetenv("TRS_PROJ_SONAME");
    pthread_barrier_init(&start_line, NULL, N_THREADS);
    for (k = 0; k < N_THREADS; k++)
        CHECK(pthread_create(&th[k], NULL, first_use, (void *)(intptr_t)k) == 0);
    for (k = 0; k < N_THREADS; k++)
        pthread_join(th[k], NULL);
    pthread_barrier_destroy(&start_line);
    for (k = 0; k < N_THREADS; k++) {
        CHECK_EQ_INT(status_of[k], TRS_OK);
        CHECK(seen[k][0] && seen[k][0] == seen[0][0] && seen[k][1] && seen[k][1] == seen[0][1]);
    }
    CHECK(((const io_gdal_table *)seen[0][0])->GDALOpenEx == &GDALOpenEx);
}

TEST(first_use_from_several_threads_loads_once) { CHECK_EQ_INT(in_child(child_concurrent_first_use), 0); }

int main(void)
{
    RUN(lazy_tables_match_the_linked_libraries);
    RUN(missing_libraries_are_named_and_entries_fail_safe);
    RUN(a_library_that_is_not_gdal_is_named);
    RUN(first_use_from_several_threads_loads_once);
    return tcheck_summary("gdal_lazy");
}
