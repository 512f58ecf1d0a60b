/* render_views.h - the views of `render --views FILE.csv` and `--orbit N`
 * (render_views.c).  GPL-2.0-or-later. */
#ifndef TRS_RENDER_VIEWS_H
#define TRS_RENDER_VIEWS_H

#include "terrascene.h"

#include <stddef.h>

/** Longest view name (bytes, without the terminating zero). */
#define RV_MAX_NAME 63

typedef struct rv_view {
    char name[RV_MAX_NAME + 1]; /* used in output file names: [A-Za-z0-9_.-] */
    trs_view view;
} rv_view;

/** Read a views CSV: a header row naming the columns, one row per view.
 *  Columns: name (required; unique, letters, digits, '_', '-', '.'),
 *  azimuth, tilt, distance, vfov, zoom (numbers), target, pos, look, up
 *  ("x,y,z", quoted; or x y z), ortho (0/1).  An empty cell keeps @p base's
 *  value (the camera options given on the command line).  On error prints
 *  "terrascene render: FILE line N, column C: ..." and returns -1 (2 for a
 *  usage error); *out is then NULL.  Free with free(). */
int rv_read_csv(const char *path, const trs_view *base, rv_view **out, size_t *n);

/** "DIR/OUT.png" + name -> "DIR/OUT_name.png" (malloc'd; NULL: no memory;
 *  @p path NULL gives NULL). */
char *rv_frame_path(const char *path, const char *name);

#endif
