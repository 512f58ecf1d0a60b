/* ring.h - validation of one polygon ring on plain arrays (ring.c): the
 * "is it simple" test in O(n log n) and the signed area.  An algorithm
 * file: no GDAL/PROJ/OIIO, no scene internals.  GPL-2.0-or-later. */
#ifndef TRS_RING_H
#define TRS_RING_H

#include "trs_internal.h"

/* Vertices handled between two progress reports of ring_self_intersects. */
#define RING_PROGRESS_EVERY 65536

/** Whether the closed ring of @p n vertices (xy: 2 doubles each, not closed:
 *  the segment n-1 -> 0 is implied, no two consecutive vertices equal)
 *  is not simple: two non-neighbouring segments meet (cross, touch or
 *  overlap; a vertex used twice counts), or two neighbouring segments
 *  overlap (a fold-back).  Exact (Shewchuk's predicates): a Shamos-Hoey
 *  sweep, O(n log n) time, 88 bytes of memory per vertex.
 *  @p prog may be NULL; it is reported every RING_PROGRESS_EVERY vertices.
 *  @return 1 not simple, 0 simple, -1 out of memory (TRS_ERR_NOMEM),
 *  -2 cancelled by @p prog (ctx then holds "cancelled").  n < 3: 1. */
int ring_self_intersects(trs_ctx *ctx, const double *xy, size_t n, trs_progress *prog);

/** Twice the signed area (counter-clockwise positive) of the ring, summed
 *  relative to its first vertex so that a small ring far from (0, 0) keeps
 *  its digits (no cancellation of UTM-size products). */
double ring_area2(const double *xy, size_t n);

#endif
