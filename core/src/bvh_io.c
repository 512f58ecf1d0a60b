/* bvh_io.c - a BVH as one byte string and back (bvh_io.h): the scene
 * file's copy of the render BVH, so that `render --scene` does not build
 * it again.  The bytes are bvh.h's structs as they are in memory behind a
 * header that names their layout; a tree of another layout, of another
 * source, or damaged is refused with the reason and the caller builds one.
 * Plain C on bvh.h's public struct (bvh.c's builder is not touched).
 * GPL-2.0-or-later. */
#include "bvh_io.h"

#include <stdio.h>
#include <string.h>

/** Version of the tree layout this file reads and writes: bvh.h's
 *  BVH_LAYOUT_VERSION once it has one.  Bump it (there) when bvh_node4,
 *  bvh_tri4, the meaning of their fields (child encoding, empty slots,
 *  leaf blocks) or the tree bvh_build makes for the same triangles change:
 *  stored trees of another version are rebuilt. */
#ifndef BVH_LAYOUT_VERSION
#define BVH_LAYOUT_VERSION 1
#endif

static const char BVH_IO_MAGIC[8] = {'T', 'R', 'S', 'B', 'V', 'H', '4', '\0'};
/** Header words after the magic. */
enum { H_VERSION, H_NODE_SIZE, H_TRI4_SIZE, H_LEAF_MAX, H_ORDER, H_NTRIS, H_NNODES, H_NBLOCKS, H_PAYLOAD_HASH,
       H_SOURCE, H_WORDS };
#define BVH_IO_HEADER (sizeof BVH_IO_MAGIC + 8 * H_WORDS + 6 * sizeof(float))
#define BVH_IO_ORDER 0x0102030405060708ull

static uint64_t payload_hash(const bvh *b)
{
    uint64_t h = trs_hash64(0, b->nodes, b->nnodes * sizeof(bvh_node4));
    h = trs_hash64(h, b->blocks, b->nblocks * sizeof(bvh_tri4));
    h = trs_hash64(h, b->lo, sizeof b->lo);
    return trs_hash64(h, b->hi, sizeof b->hi);
}

int bvh_io_serialise(trs_ctx *ctx, const bvh *b, uint64_t source, void **out, size_t *n)
{
    uint64_t hd[H_WORDS];
    size_t nb, bb, total;
    unsigned char *p;
    *out = NULL;
    *n = 0;
    nb = b->nnodes * sizeof(bvh_node4);
    bb = b->nblocks * sizeof(bvh_tri4);
    total = BVH_IO_HEADER + nb + bb;
    p = trs_malloc(total);
    if (!p)
        return trs_err(ctx, TRS_ERR_NOMEM, "saving the render BVH: out of memory (%zu bytes)", total);
    hd[H_VERSION] = BVH_LAYOUT_VERSION;
    hd[H_NODE_SIZE] = sizeof(bvh_node4);
    hd[H_TRI4_SIZE] = sizeof(bvh_tri4);
    hd[H_LEAF_MAX] = BVH_LEAF_MAX;
    hd[H_ORDER] = BVH_IO_ORDER;
    hd[H_NTRIS] = b->ntris;
    hd[H_NNODES] = b->nnodes;
    hd[H_NBLOCKS] = b->nblocks;
    hd[H_PAYLOAD_HASH] = payload_hash(b);
    hd[H_SOURCE] = source;
    memcpy(p, BVH_IO_MAGIC, sizeof BVH_IO_MAGIC);
    memcpy(p + sizeof BVH_IO_MAGIC, hd, sizeof hd);
    memcpy(p + sizeof BVH_IO_MAGIC + sizeof hd, b->lo, sizeof b->lo);
    memcpy(p + sizeof BVH_IO_MAGIC + sizeof hd + sizeof b->lo, b->hi, sizeof b->hi);
    if (nb)
        memcpy(p + BVH_IO_HEADER, b->nodes, nb);
    if (bb)
        memcpy(p + BVH_IO_HEADER + nb, b->blocks, bb);
    *out = p;
    *n = total;
    return TRS_OK;
}



typedef struct mem_src {
    const unsigned char *p;
    size_t n;
} mem_src;

static int mem_read(void *user, void *dst, size_t n, size_t offset)
{
    const mem_src *m = user;
    if (offset > m->n || n > m->n - offset)
        return -1;
    memcpy(dst, m->p + offset, n);
    return 0;
}

int bvh_io_deserialise(trs_ctx *ctx, const void *data, size_t n, uint64_t source, size_t ntris, bvh **out,
                       char *why, size_t whysize)
{
    mem_src m;
    m.p = data;
    m.n = data ? n : 0;
    return bvh_io_read(ctx, mem_read, &m, m.n, source, ntris, out, why, whysize);
}

int bvh_io_peek_source(bvh_io_reader rd, void *user, size_t n, uint64_t *source)
{
    unsigned char p[BVH_IO_HEADER];
    uint64_t hd[H_WORDS];
    if (n < BVH_IO_HEADER || rd(user, p, BVH_IO_HEADER, 0) != 0 || memcmp(p, BVH_IO_MAGIC, sizeof BVH_IO_MAGIC))
        return BVH_IO_DAMAGED;
    memcpy(hd, p + sizeof BVH_IO_MAGIC, sizeof hd);
    *source = hd[H_SOURCE];
    return 0;
}

int bvh_io_read(trs_ctx *ctx, bvh_io_reader rd, void *user, size_t n, uint64_t source, size_t ntris, bvh **out,
                char *why, size_t whysize)
{
    unsigned char p[BVH_IO_HEADER];
    uint64_t hd[H_WORDS];
    size_t i, nb, bb;
    int k;
    bvh *b;
    *out = NULL;
    if (n < BVH_IO_HEADER || rd(user, p, BVH_IO_HEADER, 0) != 0 || memcmp(p, BVH_IO_MAGIC, sizeof BVH_IO_MAGIC)) {
        snprintf(why, whysize, "not a render BVH (no header)");
        return BVH_IO_DAMAGED;
    }
    memcpy(hd, p + sizeof BVH_IO_MAGIC, sizeof hd);
    if (hd[H_ORDER] != BVH_IO_ORDER || hd[H_VERSION] != BVH_LAYOUT_VERSION || hd[H_NODE_SIZE] != sizeof(bvh_node4) ||
        hd[H_TRI4_SIZE] != sizeof(bvh_tri4) || hd[H_LEAF_MAX] != BVH_LEAF_MAX) {
        snprintf(why, whysize, "its layout is version %llu (nodes of %llu bytes), this terrascene's is %d (%zu bytes)",
                 (unsigned long long)hd[H_VERSION], (unsigned long long)hd[H_NODE_SIZE], BVH_LAYOUT_VERSION,
                 sizeof(bvh_node4));
        return BVH_IO_OTHER_LAYOUT;
    }
    if (hd[H_SOURCE] != source || hd[H_NTRIS] != ntris) {
        snprintf(why, whysize, "it was built for another TIN (%llu triangles, this one has %zu)",
                 (unsigned long long)hd[H_NTRIS], ntris);
        return BVH_IO_STALE;
    }
    if (hd[H_NNODES] > (SIZE_MAX - BVH_IO_HEADER) / 2 / sizeof(bvh_node4) ||
        hd[H_NBLOCKS] > (SIZE_MAX - BVH_IO_HEADER) / 2 / sizeof(bvh_tri4) ||
        BVH_IO_HEADER + hd[H_NNODES] * sizeof(bvh_node4) + hd[H_NBLOCKS] * sizeof(bvh_tri4) != n ||
        hd[H_NNODES] > (uint64_t)INT32_MAX || hd[H_NBLOCKS] > (uint64_t)INT32_MAX ||
        (ntris && (!hd[H_NNODES] || !hd[H_NBLOCKS]))) {
        snprintf(why, whysize, "its size (%zu bytes) does not match its header", n);
        return BVH_IO_DAMAGED;
    }
    b = trs_calloc(1, sizeof *b);
    if (!b)
        return trs_err(ctx, TRS_ERR_NOMEM, "loading the render BVH: out of memory");
    b->ntris = ntris;
    b->nnodes = (size_t)hd[H_NNODES];
    b->nblocks = (size_t)hd[H_NBLOCKS];
    nb = b->nnodes * sizeof(bvh_node4);
    bb = b->nblocks * sizeof(bvh_tri4);
    memcpy(b->lo, p + sizeof BVH_IO_MAGIC + sizeof hd, sizeof b->lo);
    memcpy(b->hi, p + sizeof BVH_IO_MAGIC + sizeof hd + sizeof b->lo, sizeof b->hi);
    b->nodes = trs_malloc_big(nb ? nb : 1, 1);
    b->blocks = trs_malloc_big(bb ? bb : 1, 1);
    if (!b->nodes || !b->blocks) {
        bvh_destroy(b);
        return trs_err(ctx, TRS_ERR_NOMEM, "loading the render BVH: out of memory (%zu bytes)", nb + bb);
    }
    if ((nb && rd(user, b->nodes, nb, BVH_IO_HEADER) != 0) || (bb && rd(user, b->blocks, bb, BVH_IO_HEADER + nb) != 0)) {
        bvh_destroy(b);
        snprintf(why, whysize, "it cannot be read");
        return BVH_IO_DAMAGED;
    }
    if (payload_hash(b) != hd[H_PAYLOAD_HASH]) {
        bvh_destroy(b);
        snprintf(why, whysize, "its content does not match its hash");
        return BVH_IO_DAMAGED;
    }
    /* every reference in range, inner children after their parent (child
     * 0, the root, marks an empty slot): the traversal ends and reads
     * nothing outside the arrays */
    for (i = 0; i < b->nnodes; i++)
        for (k = 0; k < 4; k++) {
            int32_t c = b->nodes[i].child[k];
            if ((c > 0 && ((size_t)c <= i || (size_t)c >= b->nnodes)) || (c < 0 && (size_t)~c >= b->nblocks)) {
                bvh_destroy(b);
                snprintf(why, whysize, "node %zu names a child out of range", i);
                return BVH_IO_DAMAGED;
            }
        }
    for (i = 0; i < b->nblocks; i++)
        for (k = 0; k < 4; k++) {
            int32_t t = b->blocks[i].id[k];
            if (t < -1 || (t >= 0 && (size_t)t >= ntris)) {
                bvh_destroy(b);
                snprintf(why, whysize, "leaf %zu names a triangle out of range", i);
                return BVH_IO_DAMAGED;
            }
        }
    *out = b;
    return TRS_OK;
}
