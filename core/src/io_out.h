/* io_out.h - the one way terrascene replaces a file: write a temporary
 * file beside the target, check it, then rename it over the target.
 *
 * terrascene core, GPL-2.0-or-later.  Used by every writer (io_tin.c,
 * io_raster.c, io_image.cpp callers, the CLI's JSON/raw/OBJ/CSV outputs)
 * and by the copy-and-rename write-back of io_vector.c.
 *
 * Rules (io_out_begin .. io_out_commit):
 *   - the output is refused when it is one of the inputs (same device and
 *     inode, symlinks followed), or a folder, or a file with several hard
 *     links (a rename would break them);
 *   - a symlink is kept: the file it points to is replaced (the temporary
 *     file sits beside the link's target);
 *   - the temporary file is named ".terrascene-tmp-<pid>-<n>-<name>" (the
 *     name's extension is kept, so format-by-extension writers work);
 *   - commit: the file is fsync'd, must be non-empty (or exactly the
 *     expected size), gets the mode and owner of the file it replaces,
 *     is renamed over the target, and the folder is fsync'd;
 *   - until the rename the target is untouched: a failed or killed write
 *     leaves the old file as it was;
 *   - io_out_begin removes stale ".terrascene-tmp-<pid>-*" files and
 *     ".terrascene-write-<pid>-*" folders of processes that no longer run
 *     (folders of the older unnamed form ".terrascene-write-XXXXXX" once
 *     they are IO_OUT_STALE_LEGACY_S old).
 * Messages name @p what (e.g. "tin output") and the path, and the cause
 * (strerror). */
#ifndef TRS_IO_OUT_H
#define TRS_IO_OUT_H

#include "trs_internal.h"

#include <sys/types.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Age (seconds) after which a legacy ".terrascene-write-XXXXXX" folder
 *  without a process id in its name counts as stale. */
#define IO_OUT_STALE_LEGACY_S 3600

typedef struct io_out {
    char *target;  /* the file replaced in the end (a symlink's target) */
    char *tmp;     /* the temporary file to write */
    const char *what;
    int had_old;   /* target existed: keep mode/uid/gid */
    unsigned mode;
    uid_t uid;
    gid_t gid;
} io_out;

/** Prepare replacing @p path.  @p inputs: NULL-terminated list of paths
 *  this run reads (NULL entries skipped up to @p ninputs; may be NULL).
 *  On success o->tmp is the path to write (it does not exist yet). */
int io_out_begin(trs_ctx *ctx, const char *what, const char *path, const char *const *inputs,
                 size_t ninputs, io_out *o);

/** fsync, check (non-empty; exactly @p expect_size bytes when >= 0), keep
 *  mode and owner, rename over the target, fsync the folder.  On failure
 *  the temporary file is removed and the target is untouched.  Frees @p o
 *  either way. */
int io_out_commit(trs_ctx *ctx, io_out *o, long long expect_size);

/** Remove the temporary file and free @p o (no-op on a zeroed io_out). */
void io_out_abort(io_out *o);

/** 1 when @p a and @p b name the same existing file (device and inode,
 *  symlinks followed). */
int io_out_same_file(const char *a, const char *b);

/** Remove stale terrascene temporaries (see above) in folder @p dir. */
void io_out_clean_stale(const char *dir);

/** fsync a folder (0 on success). */
int io_out_fsync_dir(const char *dir);

/** Resolve @p path to the file a write should replace: symlinks followed
 *  (a dangling link: the path it names), trs_malloc'd; NULL on no memory
 *  or a link loop (errno set). */
char *io_out_resolve(const char *path);

/** Same-file check of @p path against Shapefile-style sidecars: 1 when
 *  @p out is @p in or one of in's sidecars (.shp .shx .dbf .prj .cpg
 *  .qix .sbn .sbx) by the same stem. */
int io_out_collides(const char *out, const char *in);

#ifdef __cplusplus
}
#endif
#endif
