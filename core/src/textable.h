/* textable.h - the texture-table rule shared by every front end
 * (textable.c; the rule is written at the top of textable.c and in
 * terrascene.h).  GPL-2.0-or-later. */
#ifndef TRS_TEXTABLE_H
#define TRS_TEXTABLE_H

#include "io_vector.h"

/** The rows of a texture table from its cells: @p names the @p ncols column
 *  names, @p cells nrows x ncols texts row by row (NULL = an unset cell),
 *  @p base_dir the absolute folder relative image paths are joined to (NULL:
 *  paths kept as given), @p where the prefix of every message ("textures
 *  'x.csv'"), @p id_col / @p veg_col / @p path_col the column names (NULL:
 *  "id", "vegetation", "path", the public rule).  Fills out->n, ids, veg, paths (not path / layer).
 *  TRS_ERR_INPUT (the message names the row and column), TRS_ERR_NOMEM;
 *  on failure *out holds no rows. */
int textable_from_cells(trs_ctx *ctx, const char *where, size_t ncols, const char *const *names,
                        size_t nrows, const char *const *cells, const char *base_dir,
                        const char *id_col, const char *veg_col, const char *path_col,
                        io_textures *out);

/** Free the rows filled by textable_from_cells (not path / layer). */
void textable_free(io_textures *t);

/** Lexically normalise an absolute path in place ("//", "/./", "/../"). */
void textable_normalize_path(char *p);

/** Absolute folder of a file path, lexical like Python's os.path.abspath.
 *  TRS_OK, TRS_ERR_NOMEM, TRS_ERR_IO (no current directory). */
int textable_abs_dir_of(const char *path, char **out);

#endif
