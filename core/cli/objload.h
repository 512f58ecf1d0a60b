/* objload.h - a small Wavefront OBJ reader for the command-line tool
 * (objload.c).  GPL-2.0-or-later.
 *
 * Reads `v x y z [w]` (extra numbers such as vertex colours are ignored),
 * `vt u [v [w]]`, `f` with the forms i, i/t, i/t/n and i//n, 1-based or
 * negative (relative) indices, polygons fan-triangulated (corner 0, k, k+1),
 * and `g NAME` groups (the whole rest of the line is the name; faces before
 * any `g` go to the group "default").  Every other statement (vn, o, s,
 * usemtl, mtllib, l, p, comments) is skipped.  Lines may end in CRLF.
 *
 * All arrays are allocated with the library's trs_alloc (terrascene.h: each
 * one may go to trs_free); release the mesh with
 * obj_mesh_free().  Not thread-shared; any thread may load its own. */
#ifndef TRS_CLI_OBJLOAD_H
#define TRS_CLI_OBJLOAD_H

#include <stddef.h>
#include <stdint.h>

typedef struct obj_mesh {
    size_t nv;          /* vertices */
    double *xyz;        /* 3 per vertex, file order */
    size_t nvt;         /* texture coordinates */
    double *vt;         /* 2 per texture coordinate (u, v) */
    size_t nt;          /* triangles (after fan triangulation) */
    int32_t *tri;       /* 3 per triangle: 0-based vertex indices */
    int32_t *tri_vt;    /* 3 per triangle: 0-based vt indices, -1 where a corner has
                           none; NULL when no face corner names a vt */
    int32_t *tri_group; /* per triangle: index into groups */
    size_t ngroups;     /* groups that hold at least one face, first-use order */
    char **groups;      /* ngroups NUL-terminated names */
    size_t nfaces;      /* polygon faces read (before triangulation) */
    size_t ndup;        /* triangles dropped as repeats of an earlier one */
    int32_t *tri_src;   /* per kept triangle: its index among the file's triangles
                           (before the repeats were dropped); NULL when none was */
} obj_mesh;

/** Load @p path into @p out (zeroed first).  On failure returns non-zero,
 *  leaves @p out empty (nothing to free) and writes "PATH:LINE: message"
 *  (or "PATH: message") into @p err (@p errlen bytes, may be 0).
 *  Return codes: 0 ok, TRS_ERR_IO (cannot open / read), TRS_ERR_INPUT
 *  (syntax, bad number, index out of range, face with < 3 corners, no
 *  vertices), TRS_ERR_NOMEM. */
int obj_load(const char *path, obj_mesh *out, char *err, size_t errlen);

/** Release what obj_load allocated and zero @p m (NULL: no-op). */
void obj_mesh_free(obj_mesh *m);

#endif
