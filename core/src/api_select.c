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

/* The names of a message ("'a', 'b'"), cut at the buffer's end. */
typedef struct name_list {
    char buf[1024];
    size_t len, n;
} name_list;

static void name_list_add(name_list *l, const char *text)
{
    int w = snprintf(l->buf + l->len, sizeof l->buf - l->len, "%s", text);
    if (w > 0 && (size_t)w < sizeof l->buf - l->len)
        l->len += (size_t)w;
}

/* The texture row of each vegetation field (INT32_MAX when the table has
 * none: listed in @p missing). */
static void select_veg_rows(const trs_scene *s, int32_t *veg_row, name_list *missing)
{
    size_t i;
    for (i = 0; i < s->nveg; i++) {
        veg_row[i] = select_find_row(s->ntex, s->tex_veg, s->veg_names[i]);
        if (veg_row[i] < 0) {
            char item[sizeof missing->buf];
            snprintf(item, sizeof item, "%s'%s'", missing->n ? ", " : "", s->veg_names[i]);
            name_list_add(missing, item);
            missing->n++;
            veg_row[i] = INT32_MAX;
        }
    }
}

/* Parcels whose areas are all zero or NULL need the unused type's row:
 * named once in @p missing when the table has none (the unused type may
 * also be a vegetation field listed already). */
static void select_name_unused(const trs_scene *s, const int32_t *veg_row, const char *unused_type,
                               name_list *missing)
{
    char item[sizeof missing->buf];
    size_t k;
    int listed = 0;
    for (k = 0; k < s->nveg; k++)
        if (veg_row[k] == INT32_MAX && !strcmp(s->veg_names[k], unused_type))
            listed = 1;
    if (listed)
        snprintf(item, sizeof item, " (also the type for parcels whose areas are all zero or NULL)");
    else
        snprintf(item, sizeof item, "%s'%s' (the type for parcels whose areas are all zero or NULL)",
                 missing->n ? ", " : "", unused_type);
    name_list_add(missing, item);
    if (!listed)
        missing->n++;
}

/* The selection into the scene (it takes *prow and *pveg). */
static int select_store(trs_ctx *ctx, trs_scene *s, const char *unused_type, int32_t **prow, int32_t **pveg)
{
    size_t i;
    for (i = 0; i < s->nparcels; i++)
        if ((*prow)[i] == INT32_MAX) /* cannot happen: missing rows were reported */
            return trs_err(ctx, TRS_ERR_INTERNAL, "trs_scene_select_textures: unresolved row");
    scene_drop_selection(s);
    trs_mfree(s->unused_type);
    s->unused_type = trs_strdup(unused_type);
    if (!s->unused_type)
        return trs_err(ctx, TRS_ERR_NOMEM, "trs_scene_select_textures: out of memory");
    s->parcel_tex = *prow;
    s->parcel_veg = *pveg;
    *prow = *pveg = NULL;
    s->selected = 1;
    return TRS_OK;
}

TRS_API int trs_scene_select_textures(trs_ctx *ctx, trs_scene *s, const trs_select_opts *opts)
{
    trs_select_opts def;
    int32_t *veg_row = NULL, *prow = NULL, *pveg = NULL, unused_row;
    name_list missing;
    size_t fallback;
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
    /* each parcel's row (select.c's rule), every missing row named */
    memset(&missing, 0, sizeof missing);
    select_veg_rows(s, veg_row, &missing);
    unused_row = select_find_row(s->ntex, s->tex_veg, opts->unused_type);
    fallback = select_dominant(s->nparcels, s->nveg, s->areas, veg_row, unused_row, prow, pveg);
    if (fallback && unused_row < 0)
        select_name_unused(s, veg_row, opts->unused_type, &missing);
    /* the images, checked (and loaded) before the answer */
    if (opts->check_images) {
        rc = scene_load_textures(ctx, s, NULL);
        if (rc == TRS_ERR_NOMEM)
            goto done;
    }
    if (missing.n) {
        char imgmsg[TRS_ERRMSG_MAX];
        snprintf(imgmsg, sizeof imgmsg, "%s", rc != TRS_OK ? trs_ctx_errmsg(ctx) : "");
        rc = trs_err(ctx, TRS_ERR_INPUT, "no texture row for vegetation type%s %s%s%s", missing.n == 1 ? "" : "s",
                     missing.buf, imgmsg[0] ? "; also " : "", imgmsg);
        goto done;
    }
    if (rc == TRS_OK)
        rc = select_store(ctx, s, opts->unused_type, &prow, &pveg);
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
