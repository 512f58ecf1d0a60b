/* gdal_lazy.c - loads GDAL and PROJ on first use (dlopen of the SONAMEs
 * the build found, TRS_GDAL_SONAME_BUILT / TRS_PROJ_SONAME_BUILT, then
 * dlsym of every function gdal_lazy.h lists) under pthread_once, so
 * libterrascene.so does not link them: a process that reads no GIS file
 * and transforms no coordinate (render --scene, --help) never maps the
 * ~110 libraries GDAL pulls in.  Inside QGIS or next to the GDAL Python
 * bindings, dlopen of the same SONAME returns the copy already loaded.
 * The libraries are never closed (GDAL keeps drivers, threads and exit
 * handlers).
 *
 * Test hook (for the tests only, not a setting): TRS_GDAL_SONAME /
 * TRS_PROJ_SONAME in the environment replace the built SONAMEs, so a test
 * can point them to a missing name and check the error.
 * GPL-2.0-or-later. */
#define IO_LAZY_NO_REDIRECT 1
#include "gdal_lazy.h"

#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef TRS_GDAL_SONAME_BUILT
#error "TRS_GDAL_SONAME_BUILT (libgdal's SONAME) must be defined by the build"
#endif
#ifndef TRS_PROJ_SONAME_BUILT
#error "TRS_PROJ_SONAME_BUILT (libproj's SONAME) must be defined by the build"
#endif

/** Size of the buffer keeping why a library could not be loaded. */
#define LAZY_WHY_MAX 768

_Static_assert(sizeof TRS_GDAL_SONAME_BUILT > 1 && sizeof TRS_PROJ_SONAME_BUILT > 1,
               "the build found no SONAME for libgdal.so / libproj.so (objdump -p)");
_Static_assert(sizeof(void *) == sizeof(void (*)(void)), "dlsym's object pointers must hold a function pointer");

/* The stubs a table entry holds while its library is not loaded.  Reaching
 * one is a bug (a path that skipped io_gdal_need / io_proj_need while the
 * library cannot be loaded): it returns zero / NULL / an error coordinate,
 * which the callers treat as failure, instead of jumping through NULL.  A
 * stub is called through its entry's own type; it ignores the arguments
 * and returns in the register (or hidden struct) that type returns in. */
static intptr_t stub_I(void) { return 0; }
static double stub_D(void) { return 0.0; }
static PJ_COORD stub_C(void)
{
    PJ_COORD c;
    c.v[0] = c.v[1] = c.v[2] = c.v[3] = HUGE_VAL; /* PROJ's error coordinate */
    return c;
}
static PJ_FACTORS stub_F(void)
{
    PJ_FACTORS f;
    memset(&f, 0, sizeof f);
    return f;
}

/* The kinds, checked by the compiler: a D / C / F entry is compatible with
 * a function of unspecified parameters returning double / PJ_COORD /
 * PJ_FACTORS, an I entry with none of those nor float.  (An entry with a
 * float, char or short parameter would fail the D / C / F check and pass
 * the I one whatever it returns: none has one today.) */
#define LAZY_RETURNS(name, T) __builtin_types_compatible_p(__typeof__(name), T())
#define LAZY_KIND_I(name)                                                                            \
    (!LAZY_RETURNS(name, double) && !LAZY_RETURNS(name, float) && !LAZY_RETURNS(name, PJ_COORD) && \
     !LAZY_RETURNS(name, PJ_FACTORS))
#define LAZY_KIND_D(name) LAZY_RETURNS(name, double)
#define LAZY_KIND_C(name) LAZY_RETURNS(name, PJ_COORD)
#define LAZY_KIND_F(name) LAZY_RETURNS(name, PJ_FACTORS)
#define LAZY_KIND_CHECK(name, kind) _Static_assert(LAZY_KIND_##kind(name), #name ": wrong stub kind in gdal_lazy.h");
IO_GDAL_FUNCS(LAZY_KIND_CHECK)
IO_PROJ_FUNCS(LAZY_KIND_CHECK)
#undef LAZY_KIND_CHECK

#define LAZY_STUB(name, kind) (__typeof__(name) *)(void (*)(void))stub_##kind,
static const io_gdal_table gdal_stubs = {IO_GDAL_FUNCS(LAZY_STUB)};
static const io_proj_table proj_stubs = {IO_PROJ_FUNCS(LAZY_STUB)};
#undef LAZY_STUB

/* One entry: its name and where it lies in its table. */
typedef struct lazy_sym {
    const char *name;
    size_t offset;
} lazy_sym;

#define LAZY_GDAL_SYM(name, kind) {#name, offsetof(io_gdal_table, name)},
#define LAZY_PROJ_SYM(name, kind) {#name, offsetof(io_proj_table, name)},
static const lazy_sym gdal_syms[] = {IO_GDAL_FUNCS(LAZY_GDAL_SYM)};
static const lazy_sym proj_syms[] = {IO_PROJ_FUNCS(LAZY_PROJ_SYM)};
#undef LAZY_GDAL_SYM
#undef LAZY_PROJ_SYM

/* One library: what pthread_once fills, read-only afterwards. */
typedef struct lazy_lib {
    const char *label;    /* "GDAL" */
    const char *built;    /* the SONAME found at build time */
    const char *hook;     /* the test hook's environment variable */
    const lazy_sym *syms; /* the table's entries */
    size_t nsyms;
    void *table;          /* filled here, published when complete */
    char why[LAZY_WHY_MAX];
    int ok;
} lazy_lib;

static io_gdal_table gdal_table;
static io_proj_table proj_table;
static lazy_lib gdal_lib = {"GDAL", TRS_GDAL_SONAME_BUILT, "TRS_GDAL_SONAME", gdal_syms,
                            sizeof gdal_syms / sizeof gdal_syms[0], &gdal_table, "", 0};
static lazy_lib proj_lib = {"PROJ", TRS_PROJ_SONAME_BUILT, "TRS_PROJ_SONAME", proj_syms,
                            sizeof proj_syms / sizeof proj_syms[0], &proj_table, "", 0};
static pthread_once_t gdal_once = PTHREAD_ONCE_INIT;
static pthread_once_t proj_once = PTHREAD_ONCE_INIT;

_Atomic(const io_gdal_table *) io_gdal_loaded = NULL;
_Atomic(const io_proj_table *) io_proj_loaded = NULL;

/* dlopen + every dlsym; on failure lib->why says why and nothing is kept
 * (the handle stays open: closing a half-used GDAL is not safe either). */
static void lazy_load(lazy_lib *lib)
{
    const char *soname = getenv(lib->hook);
    void *h;
    size_t i;
    if (!soname || !*soname)
        soname = lib->built;
    dlerror();
    h = dlopen(soname, RTLD_LAZY | RTLD_GLOBAL);
    if (!h) {
        const char *e = dlerror();
        snprintf(lib->why, sizeof lib->why, "%s", e ? e : soname);
        if (!strstr(lib->why, soname)) /* name the library when the cause does not */
            snprintf(lib->why, sizeof lib->why, "%s: %s", soname, e ? e : "cannot be opened");
        return;
    }
    for (i = 0; i < lib->nsyms; i++) {
        void *sym;
        dlerror();
        sym = dlsym(h, lib->syms[i].name);
        if (!sym) {
            const char *e = dlerror();
            snprintf(lib->why, sizeof lib->why, "%s has no %s: %s", soname, lib->syms[i].name,
                     e ? e : "symbol not found");
            return;
        }
        /* object pointer to function pointer: memcpy, as ISO C has no cast */
        memcpy((char *)lib->table + lib->syms[i].offset, &sym, sizeof sym);
    }
    lib->ok = 1;
}

static void gdal_load_once(void)
{
    lazy_load(&gdal_lib);
    if (gdal_lib.ok)
        atomic_store_explicit(&io_gdal_loaded, &gdal_table, memory_order_release);
}

static void proj_load_once(void)
{
    lazy_load(&proj_lib);
    if (proj_lib.ok)
        atomic_store_explicit(&io_proj_loaded, &proj_table, memory_order_release);
}

const io_gdal_table *io_gdal_fns_slow(void)
{
    pthread_once(&gdal_once, gdal_load_once);
    return gdal_lib.ok ? &gdal_table : &gdal_stubs;
}

const io_proj_table *io_proj_fns_slow(void)
{
    pthread_once(&proj_once, proj_load_once);
    return proj_lib.ok ? &proj_table : &proj_stubs;
}

static int lazy_fail(trs_ctx *ctx, const lazy_lib *lib, const char *fmt, va_list ap)
{
    char what[TRS_ERRMSG_MAX / 2];
    vsnprintf(what, sizeof what, fmt, ap);
    return trs_err(ctx, TRS_ERR_IO, "%s: %s could not be loaded (%s)", what, lib->label, lib->why);
}

int io_gdal_need(trs_ctx *ctx, const char *fmt, ...)
{
    va_list ap;
    int rc;
    pthread_once(&gdal_once, gdal_load_once);
    if (gdal_lib.ok)
        return TRS_OK;
    va_start(ap, fmt);
    rc = lazy_fail(ctx, &gdal_lib, fmt, ap);
    va_end(ap);
    return rc;
}

int io_proj_need(trs_ctx *ctx, const char *fmt, ...)
{
    va_list ap;
    int rc;
    pthread_once(&proj_once, proj_load_once);
    if (proj_lib.ok)
        return TRS_OK;
    va_start(ap, fmt);
    rc = lazy_fail(ctx, &proj_lib, fmt, ap);
    va_end(ap);
    return rc;
}
