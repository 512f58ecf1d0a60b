/* bvh_io.h - a BVH (bvh.h's public struct) as one byte string and back
 * (bvh_io.c), so that a scene file keeps the tree `render --scene` would
 * otherwise build.  Plain C, no foreign header.  GPL-2.0-or-later. */
#ifndef TRS_BVH_IO_H
#define TRS_BVH_IO_H

#include "bvh.h"

/** The serialised form of @p b: a header (magic, layout version, the sizes
 *  of bvh_node4 / bvh_tri4, BVH_LEAF_MAX, byte order, counts, bounds, the
 *  payload's hash and @p source, the caller's hash of what the tree was
 *  built from) then the nodes and blocks as they are in memory.  *out is
 *  trs_malloc'd (trs_mfree), *n its size.  TRS_ERR_NOMEM. */
int bvh_io_serialise(trs_ctx *ctx, const bvh *b, uint64_t source, void **out, size_t *n);

/** Outcomes of bvh_io_deserialise besides TRS_OK. */
enum {
    BVH_IO_OTHER_LAYOUT = 1, /* written for another layout (version, sizes, byte order) */
    BVH_IO_STALE = 2,        /* built from another source (source hash differs) */
    BVH_IO_DAMAGED = 3       /* truncated, hash mismatch, or an index out of range */
};

/** A BVH back from @p n bytes at @p data, checked: the layout, @p source
 *  against the recorded source hash, @p ntris, the payload's hash, and
 *  every child and triangle index (children after their parent, so the
 *  traversal ends).  TRS_OK with *out (bvh_destroy), one of the BVH_IO_*
 *  outcomes with *out NULL and a reason in @p why, or TRS_ERR_NOMEM. */
int bvh_io_deserialise(trs_ctx *ctx, const void *data, size_t n, uint64_t source, size_t ntris, bvh **out,
                       char *why, size_t whysize);

/** Reads @p n bytes at @p offset of a serialised BVH into @p dst; 0 on
 *  success. */
typedef int (*bvh_io_reader)(void *user, void *dst, size_t n, size_t offset);

/** bvh_io_deserialise from a reader of @p n bytes (a database blob read
 *  straight into the tree's arrays: no copy of the whole).  A failing
 *  read is BVH_IO_DAMAGED. */
int bvh_io_read(trs_ctx *ctx, bvh_io_reader rd, void *user, size_t n, uint64_t source, size_t ntris, bvh **out,
                char *why, size_t whysize);

/** The source hash the header of the @p n serialised bytes behind @p rd
 *  names, so that a reader may read the tree (bvh_io_read with it) before
 *  it has the source arrays to hash, and compare the two afterwards.
 *  0, or BVH_IO_DAMAGED without a header. */
int bvh_io_peek_source(bvh_io_reader rd, void *user, size_t n, uint64_t *source);

#endif
