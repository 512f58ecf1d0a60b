/* api_select.c - the selection stage: each parcel's texture (the dominant
 * vegetation, select.c's rule) and the queries on it.  Validates its public
 * arguments (like every api_<stage>.c).  GPL-2.0-or-later. */
#include "trs_internal.h"
#include "io.h"
#include "scene.h"
#include "select.h"

#include <stdio.h>
#include <string.h>

TRS_API void trs_select_opts_init(trs_select_opts *opts)
{
    if (!opts)
        return;
    opts->unused_type = "unused";
    opts->check_images = 1;
}

TRS_API int trs_scene_select_textures(trs_ctx *ctx, trs_scene *s, const trs_select_opts *opts)
{
    trs_select_opts def;
    int32_t *veg_row = NULL, *prow = NULL, *pveg = NULL, unused_row;
    char missing[1024];
    size_t mlen = 0, nmissing = 0, i, fallback;
    int rc = TRS_OK;
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_select_textures: scene is NULL");
    if (!opts) {
        trs_select_opts_init(&def);
        opts = &def;
    }
    if (!opts->unused_type || !*opts->unused_type)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_select_textures: unused_type is empty");
    if (!s->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_select_textures: the scene has no parcels");
    if (!s->ntex)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_select_textures: the scene has no texture table");
    veg_row = trs_mallocarray(s->nveg, sizeof *veg_row);
    prow = trs_mallocarray(s->nparcels, sizeof *prow);
    pveg = trs_mallocarray(s->nparcels, sizeof *pveg);
    if (!veg_row || !prow || !pveg) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_select_textures: out of memory");
        goto done;
    }
    missing[0] = 0;
    for (i = 0; i < s->nveg; i++) {
        veg_row[i] = select_find_row(s->ntex, s->tex_veg, s->veg_names[i]);
        if (veg_row[i] < 0) {
            int w = snprintf(missing + mlen, sizeof missing - mlen, "%s'%s'", nmissing ? ", " : "",
                             s->veg_names[i]);
            if (w > 0 && (size_t)w < sizeof missing - mlen)
                mlen += (size_t)w;
            nmissing++;
            veg_row[i] = INT32_MAX;
        }
    }
    unused_row = select_find_row(s->ntex, s->tex_veg, opts->unused_type);
    fallback = select_dominant(s->nparcels, s->nveg, s->areas, veg_row, unused_row, prow, pveg);
    if (fallback && unused_row < 0) {
        /* name it once: the unused type may also be a vegetation field
         * listed above */
        size_t k;
        int listed = 0, w = 0;
        for (k = 0; k < s->nveg; k++)
            if (veg_row[k] == INT32_MAX && !strcmp(s->veg_names[k], opts->unused_type))
                listed = 1;
        if (listed)
            w = snprintf(missing + mlen, sizeof missing - mlen,
                         " (also the type for parcels whose areas are all zero or NULL)");
        else
            w = snprintf(missing + mlen, sizeof missing - mlen, "%s'%s' (the type for parcels whose areas are all "
                         "zero or NULL)", nmissing ? ", " : "", opts->unused_type);
        if (w > 0 && (size_t)w < sizeof missing - mlen)
            mlen += (size_t)w;
        if (!listed)
            nmissing++;
    }
    if (opts->check_images) {
        rc = scene_load_textures(ctx, s, NULL);
        if (rc == TRS_ERR_NOMEM)
            goto done;
    }
    if (nmissing) {
        char imgmsg[TRS_ERRMSG_MAX];
        snprintf(imgmsg, sizeof imgmsg, "%s", rc != TRS_OK ? trs_ctx_errmsg(ctx) : "");
        rc = trs_err(ctx, TRS_ERR_INPUT, "no texture row for vegetation type%s %s%s%s", nmissing == 1 ? "" : "s",
                     missing, imgmsg[0] ? "; also " : "", imgmsg);
        goto done;
    }
    if (rc != TRS_OK)
        goto done;
    for (i = 0; i < s->nparcels; i++)
        if (prow[i] == INT32_MAX) { /* cannot happen: missing rows were reported */
            rc = trs_err(ctx, TRS_ERR_INTERNAL, "trs_scene_select_textures: unresolved row");
            goto done;
        }
    scene_drop_selection(s);
    trs_mfree(s->unused_type);
    s->unused_type = trs_strdup(opts->unused_type);
    if (!s->unused_type) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_select_textures: out of memory");
        goto done;
    }
    s->parcel_tex = prow;
    s->parcel_veg = pveg;
    prow = pveg = NULL;
    s->selected = 1;
done:
    trs_mfree(veg_row);
    trs_mfree(prow);
    trs_mfree(pveg);
    return rc;
}

TRS_API int trs_scene_parcel_texture(trs_ctx *ctx, const trs_scene *s, size_t i, size_t *texture_row,
                                     const char **vegetation)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_parcel_texture: scene is NULL");
    if (!s->selected)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_parcel_texture: call trs_scene_select_textures first");
    if (i >= s->nparcels)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_parcel_texture: index %zu out of range (%zu parcels)", i,
                       s->nparcels);
    if (texture_row)
        *texture_row = (size_t)s->parcel_tex[i];
    if (vegetation)
        *vegetation = s->parcel_veg[i] < 0 ? s->unused_type : s->veg_names[s->parcel_veg[i]];
    return TRS_OK;
}

TRS_API int trs_scene_texture_row(trs_ctx *ctx, const trs_scene *s, size_t row, int64_t *id,
                                  const char **vegetation, const char **path)
{
    if (!ctx)
        return TRS_ERR_MISUSE;
    if (!s)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_texture_row: scene is NULL");
    if (row >= s->ntex)
        return trs_err(ctx, TRS_ERR_MISUSE, "trs_scene_texture_row: row %zu out of range (%zu rows)", row, s->ntex);
    if (id)
        *id = s->tex_id[row];
    if (vegetation)
        *vegetation = s->tex_veg[row];
    if (path)
        *path = s->tex_path[row];
    return TRS_OK;
}
