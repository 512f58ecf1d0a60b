/* scenefile.h - scene files (trs_scene_save / trs_scene_load in
 * scenefile.c, the GeoPackage edge) and the SHA-256 of their input records
 * (scenefile_hash.c, plain C).  GPL-2.0-or-later. */
#ifndef TRS_SCENEFILE_H
#define TRS_SCENEFILE_H

#include "trs_internal.h"

/** Version of the scene file layout (terrascene_settings key
 *  format_version); a loader refuses a newer one. */
#define SF_FORMAT_VERSION 1

/** SHA-256 of @p n bytes as 64 lower-case hex digits. */
void sf_sha256_bytes(const void *data, size_t n, char hex[65]);
/** SHA-256 of a file's content.  TRS_ERR_IO naming @p what and the file,
 *  TRS_ERR_NOMEM. */
int sf_sha256_file(trs_ctx *ctx, const char *path, const char *what, char hex[65]);

#endif
