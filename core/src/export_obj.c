/* export_obj.c - the scene as a textured Wavefront OBJ + MTL: 'v' in the
 * working CRS, 'vt' per parcel surface, one group per surface, "outside"
 * last with the ground texture; the texture images copied beside it (or
 * named where they are: the layout `flatten -o` has always written).
 * GPL-2.0-or-later. */
#include "export.h"
#include "io_out.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

static const char *base_name(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

static int close_out(trs_ctx *ctx, exp_pending *set, FILE *f, io_out *out, const char *path)
{
    if (fflush(f) != 0 || ferror(f)) {
        int e = errno;
        fclose(f);
        io_out_abort(out);
        return trs_err(ctx, TRS_ERR_IO, "export: writing '%s' failed: %s; the old file is kept", path, strerror(e));
    }
    if (fclose(f) != 0) {
        int e = errno;
        io_out_abort(out);
        return trs_err(ctx, TRS_ERR_IO, "export: writing '%s' failed: %s; the old file is kept", path, strerror(e));
    }
    return exp_pending_add(ctx, set, out, -1);
}

static const char *surface_material(const exp_scene *e, const exp_surface *sf)
{
    int32_t p = sf->parcel;
    if (p < 0)
        return "ground";
    if (e->textured && sf->tex_row >= 0 && (size_t)sf->tex_row < e->ntex)
        return e->tex[sf->tex_row].material; /* a mixed-crop strip: its crop's */
    if (e->textured && e->parcel_tex[p] >= 0 && (size_t)e->parcel_tex[p] < e->ntex)
        return e->tex[e->parcel_tex[p]].material;
    return "parcel";
}

static int write_obj_file(trs_ctx *ctx, exp_pending *set, const exp_scene *e, const char *path,
                          const char *mtl_base)
{
    const trs_export_opts *o = e->opts;
    int32_t *vmap = NULL, *vtmap = NULL;
    size_t t, s, nvout = 0, nvt = 0, tend;
    io_out out;
    FILE *f;
    int rc = io_out_begin(ctx, "OBJ output", path, NULL, 0, &out);
    if (rc)
        return rc;
    f = fopen(out.tmp, "w");
    if (!f) {
        rc = trs_err(ctx, TRS_ERR_IO, "export: cannot create '%s': %s", path, strerror(errno));
        io_out_abort(&out);
        return rc;
    }
    vmap = trs_mallocarray(e->nv + 1, sizeof *vmap);
    vtmap = trs_mallocarray(e->nv + 1, sizeof *vtmap);
    if (!vmap || !vtmap) {
        trs_mfree(vmap);
        trs_mfree(vtmap);
        fclose(f);
        io_out_abort(&out);
        return trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
    }
    if (o->comment)
        fprintf(f, "# terrascene %s %s: %s\n", trs_version(), o->producer, o->comment);
    else
        fprintf(f, "# terrascene %s %s: method %s\n", trs_version(), o->producer, exp_map_name(e->map[0]));
    fprintf(f, "# v: working CRS %s, metres; vt: v up\n", e->crs ? e->crs : "(unknown)");
    fprintf(f, "mtllib %s\n", mtl_base);
    for (t = 0; t < e->nv; t++)
        vmap[t] = vtmap[t] = -1;
    /* vertices in order of first use: parcel triangles (TIN order), then outside */
    tend = e->nsurf && e->surf[e->nsurf - 1].parcel < 0 ? e->nt : (e->nsurf ? 0 : 0);
    {
        size_t pend = 0;
        for (s = 0; s < e->nsurf; s++)
            if (e->surf[s].parcel >= 0)
                pend += e->surf[s].t1 - e->surf[s].t0;
        /* parcel triangles are the TIN's first pend triangles */
        if (!tend)
            tend = pend;
    }
    for (t = 0; t < tend; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            int32_t v = e->tris[3 * t + (size_t)k];
            if (vmap[v] < 0) {
                vmap[v] = (int32_t)++nvout;
                fprintf(f, "v %.9f %.9f %.9f\n", e->xyz[3 * (size_t)v] + e->origin[0],
                        e->xyz[3 * (size_t)v + 1] + e->origin[1], e->xyz[3 * (size_t)v + 2] + e->origin[2]);
            }
        }
    }
    for (s = 0; s < e->nsurf; s++) {
        const exp_surface *sf = &e->surf[s];
        size_t i;
        if (sf->parcel < 0)
            fprintf(f, "g outside\n");
        else if (sf->ncomp > 1)
            fprintf(f, "g parcel_%lld_%d\n", (long long)e->fid[sf->parcel], sf->component + 1);
        else
            fprintf(f, "g parcel_%lld\n", (long long)e->fid[sf->parcel]);
        fprintf(f, "usemtl %s\n", surface_material(e, sf));
        for (i = sf->t0; i < sf->t1; i++) {
            size_t tt = (size_t)e->order[i];
            const int32_t *c = e->tris + 3 * tt;
            int k;
            for (k = 0; k < 3; k++) {
                int32_t v = c[k];
                if (vtmap[v] < 0) {
                    vtmap[v] = (int32_t)++nvt;
                    if (sf->parcel < 0)
                        fprintf(f, "vt %.12g %.12g\n", e->xyz[3 * (size_t)v] / EXP_GROUND_REPEAT,
                                e->xyz[3 * (size_t)v + 1] / EXP_GROUND_REPEAT);
                    else
                        fprintf(f, "vt %.12g %.12g\n", e->uv[0][6 * tt + 2 * (size_t)k],
                                e->uv[0][6 * tt + 2 * (size_t)k + 1]);
                }
            }
            fprintf(f, "f %d/%d %d/%d %d/%d\n", vmap[c[0]], vtmap[c[0]], vmap[c[1]], vtmap[c[1]], vmap[c[2]],
                    vtmap[c[2]]);
        }
        for (i = sf->t0; i < sf->t1; i++) { /* a vertex gets a new vt in each surface */
            const int32_t *c = e->tris + 3 * (size_t)e->order[i];
            vtmap[c[0]] = vtmap[c[1]] = vtmap[c[2]] = -1;
        }
        rc = trs_progress_report(ctx, e->prog, 0.9 * (double)(s + 1) / (double)e->nsurf, "export");
        if (rc)
            break;
    }
    trs_mfree(vmap);
    trs_mfree(vtmap);
    if (rc) {
        fclose(f);
        io_out_abort(&out);
        return rc;
    }
    return close_out(ctx, set, f, &out, path);
}

int exp_write_obj(trs_ctx *ctx, const exp_scene *e, const char *path)
{
    const trs_export_opts *o = e->opts;
    size_t n = strlen(path), dl, r, s;
    char *mtlp = NULL, *stem = NULL, *dir = NULL, *fpath = NULL;
    const char *bn = base_name(path);
    int rc = TRS_OK, outside = 0;
    exp_pending *pend = exp_pending_new();
    io_out out;
    FILE *m;
    for (s = 0; s < e->nsurf; s++)
        outside |= e->surf[s].parcel < 0;
    mtlp = trs_malloc(n + 5);
    dir = trs_malloc(n + 2);
    stem = trs_malloc(n + 1);
    fpath = trs_malloc(n + 300);
    if (!mtlp || !dir || !stem || !fpath || !pend) {
        rc = trs_err(ctx, TRS_ERR_NOMEM, "export: out of memory");
        goto done;
    }
    memcpy(mtlp, path, n + 1);
    if (n > 4 && !strcasecmp(mtlp + n - 4, ".obj"))
        mtlp[n - 4] = 0;
    strcat(mtlp, ".mtl");
    dl = (size_t)(bn - path);
    memcpy(dir, path, dl);
    dir[dl] = 0;
    memcpy(stem, bn, strlen(bn) + 1);
    if (strlen(stem) > 4 && !strcasecmp(stem + strlen(stem) - 4, ".obj"))
        stem[strlen(stem) - 4] = 0;
    /* the images, the MTL and the OBJ are written to temporary files and put
     * in place together at the end (the OBJ last): a failed export leaves
     * every old file as it was */
    rc = io_out_begin(ctx, "MTL output", mtlp, NULL, 0, &out);
    if (rc)
        goto done;
    m = fopen(out.tmp, "w");
    if (!m) {
        rc = trs_err(ctx, TRS_ERR_IO, "export: cannot create '%s': %s", mtlp, strerror(errno));
        io_out_abort(&out);
        goto done;
    }
    fprintf(m, "# terrascene %s: one material per texture image\n", o->producer);
    for (r = 0; r <= e->ntex && rc == TRS_OK; r++) {
        int row = r < e->ntex ? (int)r : -1;
        const char *mat = row >= 0 ? e->tex[row].material : "ground";
        const char *ref;
        if (row >= 0 && !(e->textured && e->tex[row].used))
            continue;
        if (row < 0 && !outside)
            continue;
        if (row >= 0 && !o->copy_textures) {
            ref = e->tex[row].path;
        } else {
            unsigned char *data = NULL;
            size_t nb = 0;
            const char *mime, *ext;
            fpath[0] = 0;
            rc = exp_image_bytes(ctx, e, row, dir[0] ? dir : ".", &data, &nb, &mime, &ext);
            if (rc == TRS_OK) {
                snprintf(fpath, n + 300, "%s%s_%s%s", dir, stem, mat, ext);
                rc = exp_write_file(ctx, pend, "OBJ texture image", fpath, data, nb);
            }
            trs_mfree(data);
            ref = base_name(fpath);
        }
        if (rc == TRS_OK)
            fprintf(m, "newmtl %s\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd %s\n\n", mat, ref);
    }
    if (rc == TRS_OK && !e->textured)
        fprintf(m, "newmtl parcel\nKa 1 1 1\nKd 0.7 0.7 0.7\nKs 0 0 0\nillum 1\n");
    if (rc) {
        fclose(m);
        io_out_abort(&out);
        goto done;
    }
    rc = close_out(ctx, pend, m, &out, mtlp);
    if (rc == TRS_OK)
        rc = write_obj_file(ctx, pend, e, path, base_name(mtlp));
    if (rc == TRS_OK)
        rc = exp_pending_commit(ctx, pend);
done:
    exp_pending_free(pend);
    trs_mfree(mtlp);
    trs_mfree(dir);
    trs_mfree(stem);
    trs_mfree(fpath);
    return rc;
}
