/* bench_gpkg.c - writing the TIN (issue 12 item 8): `tin -o X.gpkg` against
 * `-o X.obj` on the same mesh, and against GDAL's default way of writing the
 * same GeoPackage (one transaction, OGR_L_CreateFeature per triangle, the
 * R-tree filled by GDAL), all measured in this run, interleaved.  Wall
 * seconds of the write alone (fsync and rename included for ours), and the
 * ratios.  Never fails on timing.  Owner: engineer "writes" (bench_tin.c is
 * the TIN's own bench).
 *
 *   build/bench/bench_gpkg [vertices]   (default 1000000: about 2M triangles;
 *   GDAL's default writer on 50000 vertices; BENCH_GPKG_NO_GDAL=1 skips it)
 *
 * GPL-2.0-or-later. */
#include "bench_terrain.h"
#include "scene.h"
#include "tin.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#include <gdal.h>
#include <ogr_api.h>
#include <cpl_string.h>
#pragma GCC diagnostic pop

#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <unistd.h>

/** Mesh size (vertices) of the comparison with GDAL's default writer. */
#define IO_BENCH_GDAL_VERTICES 50000

static double wall(void)
{
    struct timeval tv;
    gettimeofday(&tv, NULL);
    return (double)tv.tv_sec + 1e-6 * (double)tv.tv_usec;
}

/* CPU seconds of this process (user + system): the writes are one thread,
 * so this is steadier than wall time on a busy machine */
static double cpu(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec + (double)ru.ru_stime.tv_sec +
           1e-6 * (double)ru.ru_stime.tv_usec;
}

static double fsize_mb(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0 ? (double)st.st_size / 1048576.0 : -1;
}

/* GDAL's default writer of the same layer (the baseline). */
static int gdal_default(const trs_scene *s, const char *path)
{
    const tin_mesh *m = s->tin;
    GDALDriverH drv = GDALGetDriverByName("GPKG");
    GDALDatasetH ds;
    OGRLayerH lyr;
    OGRFieldDefnH fd;
    size_t t;
    unlink(path);
    ds = GDALCreate(drv, path, 0, 0, 0, GDT_Unknown, NULL);
    if (!ds)
        return -1;
    lyr = GDALDatasetCreateLayer(ds, "tin", NULL, wkbPolygon25D, NULL);
    fd = OGR_Fld_Create("parcel_fid", OFTInteger64);
    OGR_L_CreateField(lyr, fd, TRUE);
    OGR_Fld_Destroy(fd);
    fd = OGR_Fld_Create("texture", OFTString);
    OGR_L_CreateField(lyr, fd, TRUE);
    OGR_Fld_Destroy(fd);
    GDALDatasetStartTransaction(ds, FALSE);
    for (t = 0; t < m->nt; t++) {
        OGRFeatureH f = OGR_F_Create(OGR_L_GetLayerDefn(lyr));
        OGRGeometryH poly = OGR_G_CreateGeometry(wkbPolygon25D), ring = OGR_G_CreateGeometry(wkbLinearRing);
        for (int k = 0; k <= 3; k++) {
            const double *v = m->xyz + 3 * (size_t)m->tri[3 * t + (k % 3)];
            OGR_G_AddPoint(ring, v[0] + s->origin[0], v[1] + s->origin[1], v[2] + s->origin[2]);
        }
        OGR_G_AddGeometryDirectly(poly, ring);
        OGR_F_SetGeometryDirectly(f, poly);
        OGR_F_SetFieldInteger64(f, 0, 1);
        OGR_F_SetFieldNull(f, 1);
        if (OGR_L_CreateFeature(lyr, f) != OGRERR_NONE) {
            OGR_F_Destroy(f);
            break;
        }
        OGR_F_Destroy(f);
    }
    GDALDatasetCommitTransaction(ds);
    GDALClose(ds);
    return 0;
}

/* bench_terrain.h's other helpers are for the render benches */
static void unused_helpers(void)
{
    (void)bench_cpu_now;
    (void)bench_cameras;
}

int main(int argc, char **argv)
{
    size_t nvert = argc > 1 ? (size_t)strtoull(argv[1], NULL, 10) : 1000000;
    trs_ctx *ctx = NULL;
    trs_scene *s;
    double size, t, c, best_obj = 1e30, best_gpkg = 1e30, t_gdal = -1, cpu_obj = 1e30, cpu_gpkg = 1e30;
    char dir[] = "/tmp/trs-bench-gpkg-XXXXXX", obj[64], gpkg[64], ref[64];
    int round;
    const char *skip_ref = getenv("BENCH_GPKG_NO_GDAL");
    unused_helpers();
    if (trs_ctx_create(&ctx) != TRS_OK || !mkdtemp(dir))
        return 0;
    GDALAllRegister();
    s = bench_terrain(ctx, 2 * nvert, &size);
    if (!s) {
        trs_ctx_destroy(ctx);
        return 0;
    }
    snprintf(obj, sizeof obj, "%s/tin.obj", dir);
    snprintf(gpkg, sizeof gpkg, "%s/tin.gpkg", dir);
    snprintf(ref, sizeof ref, "%s/ref.gpkg", dir);
    printf("bench_gpkg: TIN of %zu vertices, %zu triangles, written to %s\n", s->tin->nv, s->tin->nt, dir);
    for (round = 0; round < 3; round++) {
        t = wall();
        c = cpu();
        if (io_tin_write(ctx, s, obj, NULL, NULL) != TRS_OK)
            printf("  obj: %s\n", trs_ctx_errmsg(ctx));
        t = wall() - t;
        c = cpu() - c;
        best_obj = t < best_obj ? t : best_obj;
        cpu_obj = c < cpu_obj ? c : cpu_obj;
        printf("  round %d  -o .obj   %7.2f s  %7.2f s CPU  (%.0f MB)\n", round + 1, t, c, fsize_mb(obj));
        t = wall();
        c = cpu();
        if (io_tin_write(ctx, s, gpkg, NULL, NULL) != TRS_OK)
            printf("  gpkg: %s\n", trs_ctx_errmsg(ctx));
        t = wall() - t;
        c = cpu() - c;
        best_gpkg = t < best_gpkg ? t : best_gpkg;
        cpu_gpkg = c < cpu_gpkg ? c : cpu_gpkg;
        printf("  round %d  -o .gpkg  %7.2f s  %7.2f s CPU  (%.0f MB, R-tree bulk-loaded)\n", round + 1, t, c,
               fsize_mb(gpkg));
        unlink(obj);
        unlink(gpkg);
    }
    printf("bench_gpkg: best .gpkg %.2f s / best .obj %.2f s = %.2fx (write alone; goal for the whole "
           "tin command <= 2x)\n",
           best_gpkg, best_obj, best_gpkg / best_obj);
    printf("bench_gpkg: CPU: best .gpkg %.2f s / best .obj %.2f s = %.2fx\n", cpu_gpkg, cpu_obj, cpu_gpkg / cpu_obj);
    trs_scene_destroy(s);
    s = NULL;
    /* GDAL's default writer is slow: compared on a smaller mesh */
    if (!(skip_ref && *skip_ref)) {
        size_t nref = nvert < IO_BENCH_GDAL_VERTICES ? nvert : IO_BENCH_GDAL_VERTICES;
        double t_ours;
        s = bench_terrain(ctx, 2 * nref, &size);
        if (s) {
            t = wall();
            io_tin_write(ctx, s, gpkg, NULL, NULL);
            t_ours = wall() - t;
            unlink(gpkg);
            t = wall();
            gdal_default(s, ref);
            t_gdal = wall() - t;
            unlink(ref);
            printf("bench_gpkg: %zu triangles: GDAL default writer %.2f s / ours %.2f s = %.2fx faster\n",
                   s->tin->nt, t_gdal, t_ours, t_gdal / t_ours);
        }
    }
    rmdir(dir);
    trs_scene_destroy(s);
    trs_ctx_destroy(ctx);
    return 0;
}
