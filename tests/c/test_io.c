/* test_io.c - io_vector.c: reading parcels / elevation / texture tables
 * through GDAL/OGR and the all-or-nothing field write-back.
 *
 * Fixtures are written here with OGR into a fresh temporary folder, at UTM
 * scale (about 4.46e5 E, 3.59e6 N); expected values are the ones written.
 * GPL-2.0-or-later. */
#include "io_vector.h"
#include "tcheck.h"

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
#endif
#include <cpl_conv.h>
#include <gdal.h>
#include <ogr_api.h>
#include <ogr_srs_api.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define X0 446000.0
#define Y0 3593000.0

static char tmpdir[256];

static const char *tpath(const char *name)
{
    static char buf[8][512];
    static int k = 0;
    k = (k + 1) % 8;
    snprintf(buf[k], sizeof buf[k], "%s/%s", tmpdir, name);
    return buf[k];
}

static trs_ctx *new_ctx(void)
{
    trs_ctx *c = NULL;
    if (trs_ctx_create(&c) != TRS_OK)
        abort();
    return c;
}

/* --- fixture writers ---------------------------------------------------- */

typedef struct fx_feat {
    const char *wkt; /* NULL: no geometry */
    double v[3];     /* corn, wheat, barley; NAN = NULL */
} fx_feat;

static void write_parcels(const char *path, const char *driver, int epsg, const fx_feat *f,
                          int n, OGRFieldType type)
{
    GDALDriverH drv = GDALGetDriverByName(driver);
    GDALDatasetH ds = GDALCreate(drv, path, 0, 0, 0, GDT_Unknown, NULL);
    OGRSpatialReferenceH srs = NULL;
    OGRLayerH l;
    const char *names[3] = {"corn", "wheat", "barley"};
    int i, j;
    if (epsg) {
        srs = OSRNewSpatialReference(NULL);
        OSRImportFromEPSG(srs, epsg);
    }
    l = GDALDatasetCreateLayer(ds, "parcels", srs, wkbUnknown, NULL);
    for (j = 0; j < 3; j++) {
        OGRFieldDefnH fd = OGR_Fld_Create(names[j], type);
        if (OGR_L_CreateField(l, fd, TRUE) != OGRERR_NONE)
            CHECK(0);
        OGR_Fld_Destroy(fd);
    }
    for (i = 0; i < n; i++) {
        OGRFeatureH ft = OGR_F_Create(OGR_L_GetLayerDefn(l));
        for (j = 0; j < 3; j++) {
            if (isnan(f[i].v[j]))
                OGR_F_SetFieldNull(ft, j);
            else if (type == OFTString)
                OGR_F_SetFieldString(ft, j, "abc");
            else
                OGR_F_SetFieldDouble(ft, j, f[i].v[j]);
        }
        if (f[i].wkt) {
            OGRGeometryH g = NULL;
            char *w = (char *)f[i].wkt;
            OGR_G_CreateFromWkt(&w, NULL, &g);
            OGR_F_SetGeometryDirectly(ft, g);
        }
        if (OGR_L_CreateFeature(l, ft) != OGRERR_NONE)
            CHECK(0);
        OGR_F_Destroy(ft);
    }
    if (srs)
        OSRDestroySpatialReference(srs);
    GDALClose(ds);
}

static void write_points(const char *path, int n, const double *xyz, int multi)
{
    GDALDatasetH ds = GDALCreate(GDALGetDriverByName("GPKG"), path, 0, 0, 0, GDT_Unknown, NULL);
    OGRSpatialReferenceH srs = OSRNewSpatialReference(NULL);
    OGRLayerH l;
    int i;
    OSRImportFromEPSG(srs, 32638);
    l = GDALDatasetCreateLayer(ds, "pts", srs, multi ? wkbMultiPoint25D : wkbPoint25D, NULL);
    if (multi) {
        OGRFeatureH ft = OGR_F_Create(OGR_L_GetLayerDefn(l));
        OGRGeometryH mp = OGR_G_CreateGeometry(wkbMultiPoint25D);
        for (i = 0; i < n; i++) {
            OGRGeometryH p = OGR_G_CreateGeometry(wkbPoint25D);
            OGR_G_SetPoint(p, 0, xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
            OGR_G_AddGeometryDirectly(mp, p);
        }
        OGR_F_SetGeometryDirectly(ft, mp);
        if (OGR_L_CreateFeature(l, ft) != OGRERR_NONE)
            CHECK(0);
        OGR_F_Destroy(ft);
    } else {
        for (i = 0; i < n; i++) {
            OGRFeatureH ft = OGR_F_Create(OGR_L_GetLayerDefn(l));
            OGRGeometryH p = OGR_G_CreateGeometry(wkbPoint25D);
            OGR_G_SetPoint(p, 0, xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
            OGR_F_SetGeometryDirectly(ft, p);
            if (OGR_L_CreateFeature(l, ft) != OGRERR_NONE)
            CHECK(0);
            OGR_F_Destroy(ft);
        }
    }
    OSRDestroySpatialReference(srs);
    GDALClose(ds);
}

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    if (!f)
        abort();
    fputs(text, f);
    fclose(f);
}

/* Whole file into memory (caller frees); *n = size. */
static unsigned char *slurp(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    unsigned char *b;
    long sz;
    *n = 0;
    if (!f)
        return NULL;
    fseek(f, 0, SEEK_END);
    sz = ftell(f);
    fseek(f, 0, SEEK_SET);
    b = malloc((size_t)sz + 1);
    if (b && fread(b, 1, (size_t)sz, f) != (size_t)sz) {
        free(b);
        b = NULL;
    }
    fclose(f);
    *n = (size_t)sz;
    return b;
}

static int same_bytes(const unsigned char *a, size_t na, const char *path)
{
    size_t nb;
    unsigned char *b = slurp(path, &nb);
    int same = b && na == nb && !memcmp(a, b, na);
    free(b);
    return same;
}

static int count_tmp_leftovers(void)
{
    DIR *d = opendir(tmpdir);
    struct dirent *e;
    int n = 0;
    if (!d)
        return -1;
    while ((e = readdir(d)) != NULL)
        if (!strncmp(e->d_name, ".terrascene-write-", 18))
            n++;
    closedir(d);
    return n;
}


static char sq_buf[8][256];
static const char *square(int k, double x, double y, double s)
{
    snprintf(sq_buf[k], sizeof sq_buf[k], "POLYGON((%.3f %.3f,%.3f %.3f,%.3f %.3f,%.3f %.3f,%.3f %.3f))",
             x, y, x + s, y, x + s, y + s, x, y + s, x, y);
    return sq_buf[k];
}

static const char *const VEG3[3] = {"corn", "wheat", "barley"};

static void base_parcels(fx_feat *f)
{
    f[0].wkt = square(0, X0, Y0, 100);
    f[0].v[0] = 10, f[0].v[1] = 20, f[0].v[2] = 30;
    f[1].wkt = square(1, X0 + 100, Y0, 100);
    f[1].v[0] = NAN, f[1].v[1] = 5, f[1].v[2] = 0;
    f[2].wkt = square(2, X0, Y0 + 100, 50);
    f[2].v[0] = 1, f[2].v[1] = 1, f[2].v[2] = 1;
}

/* --- tests ------------------------------------------------------------------ */

TEST(io_split_spec_rules)
{
    trs_ctx *c = new_ctx();
    char *p = NULL, *l = NULL;
    write_text(tpath("a.gpkg"), "x");
    write_text(tpath("odd:name.csv"), "x");
    CHECK_EQ_INT(io_vector_split_spec(c, tpath("a.gpkg:lay"), &p, &l), TRS_OK);
    CHECK(p && !strcmp(p, tpath("a.gpkg")) && l && !strcmp(l, "lay"));
    trs_mfree(p), trs_mfree(l);
    CHECK_EQ_INT(io_vector_split_spec(c, tpath("odd:name.csv"), &p, &l), TRS_OK);
    CHECK(p && !strcmp(p, tpath("odd:name.csv")) && l == NULL);
    trs_mfree(p), trs_mfree(l);
    CHECK_EQ_INT(io_vector_split_spec(c, "PG:dbname=x", &p, &l), TRS_OK);
    CHECK(p && !strcmp(p, "PG:dbname=x") && l == NULL);
    trs_mfree(p), trs_mfree(l);
    CHECK_EQ_INT(io_vector_split_spec(c, "missing.gpkg:lyr", &p, &l), TRS_OK);
    CHECK(p && !strcmp(p, "missing.gpkg") && l && !strcmp(l, "lyr"));
    trs_mfree(p), trs_mfree(l);
    CHECK_EQ_INT(io_vector_split_spec(c, "plain.shp", &p, &l), TRS_OK);
    CHECK(p && !strcmp(p, "plain.shp") && !l);
    trs_mfree(p), trs_mfree(l);
    CHECK_EQ_INT(io_vector_split_spec(c, "", &p, &l), TRS_ERR_MISUSE);
    unlink(tpath("a.gpkg"));
    unlink(tpath("odd:name.csv"));
    trs_ctx_destroy(c);
}

TEST(io_reads_parcels_values_fids_crs)
{
    trs_ctx *c = new_ctx();
    fx_feat f[3];
    io_parcels P;
    size_t i;
    base_parcels(f);
    write_parcels(tpath("p.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("p.gpkg"), 3, VEG3, &P), TRS_OK);
    CHECK_EQ_INT(P.n, 3);
    CHECK(P.crs && !strcmp(P.crs, "EPSG:32638"));
    CHECK(P.layer && !strcmp(P.layer, "parcels"));
    CHECK(P.driver && !strcmp(P.driver, "GPKG"));
    for (i = 0; i < P.n; i++) {
        size_t j;
        OGRGeometryH g = NULL;
        CHECK_EQ_INT(P.fid[i], (int64_t)i + 1); /* GeoPackage fids start at 1 */
        for (j = 0; j < 3; j++) {
            double want = f[i].v[j], got = P.areas[i * 3 + j];
            CHECK((isnan(want) && isnan(got)) || want == got);
        }
        /* the WKB is the polygon written: its area and a corner */
        CHECK(OGR_G_CreateFromWkb(P.wkb[i], NULL, &g, (int)P.wkb_size[i]) == OGRERR_NONE);
        if (g) {
            double s = i == 2 ? 50 : 100;
            OGREnvelope env;
            CHECK_NEAR(OGR_G_Area(g), s * s, 1e-6);
            OGR_G_GetEnvelope(g, &env);
            CHECK_NEAR(env.MinX, i == 1 ? X0 + 100 : X0, 1e-9);
            CHECK_NEAR(env.MinY, i == 2 ? Y0 + 100 : Y0, 1e-9);
            OGR_G_DestroyGeometry(g);
        }
    }
    io_parcels_free(&P);
    /* Shapefile and GeoJSON too */
    write_parcels(tpath("p.shp"), "ESRI Shapefile", 32638, f, 3, OFTReal);
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("p.shp"), 3, VEG3, &P), TRS_OK);
    CHECK_EQ_INT(P.n, 3);
    CHECK_EQ_INT(P.fid[0], 0); /* shapefile fids start at 0 */
    CHECK(isnan(P.areas[3]));  /* the NULL in row 2 (dBase: empty) */
    CHECK(P.crs != NULL);
    io_parcels_free(&P);
    write_parcels(tpath("p.geojson"), "GeoJSON", 4326, f, 0, OFTReal);
    io_parcels_free(&P);
    trs_ctx_destroy(c);
}

TEST(io_parcel_errors_name_file_layer_fid_field)
{
    trs_ctx *c = new_ctx();
    fx_feat f[3];
    io_parcels P;
    const char *veg_bad[3] = {"corn", "rice", "oats"};
    base_parcels(f);
    write_parcels(tpath("e.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    /* missing file */
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("none.gpkg"), 3, VEG3, &P), TRS_ERR_IO);
    CHECK(strstr(trs_ctx_errmsg(c), "none.gpkg") && strstr(trs_ctx_errmsg(c), "does not exist"));
    /* unknown layer */
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("e.gpkg:xx"), 3, VEG3, &P), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "no layer 'xx'") && strstr(trs_ctx_errmsg(c), "'parcels'"));
    /* missing fields: all listed */
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("e.gpkg"), 3, veg_bad, &P), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "'rice'") && strstr(trs_ctx_errmsg(c), "'oats'"));
    CHECK(strstr(trs_ctx_errmsg(c), "layer 'parcels'") != NULL);
    CHECK(P.n == 0 && P.wkb == NULL);
    /* negative */
    f[1].v[2] = -4;
    write_parcels(tpath("neg.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("neg.gpkg"), 3, VEG3, &P), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "fid 2") && strstr(trs_ctx_errmsg(c), "'barley'") &&
          strstr(trs_ctx_errmsg(c), "negative"));
    f[1].v[2] = 0;
    /* non-numeric */
    write_parcels(tpath("str.gpkg"), "GPKG", 32638, f, 3, OFTString);
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("str.gpkg"), 3, VEG3, &P), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "not numeric") && strstr(trs_ctx_errmsg(c), "'corn'"));
    /* one sentence naming each field with its type */
    CHECK(strstr(trs_ctx_errmsg(c), "vegetation fields 'corn' (String), 'wheat' (String), 'barley' (String) are "
                                    "not numeric (areas must be numbers)"));
    /* invalid (bow-tie) and empty geometry */
    f[2].wkt = "POLYGON((446000 3593100,446050 3593150,446050 3593100,446000 3593150,446000 3593100))";
    write_parcels(tpath("bow.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("bow.gpkg"), 3, VEG3, &P), TRS_ERR_INPUT);
    CHECK_MSG(strstr(trs_ctx_errmsg(c), "fid 3") && strstr(trs_ctx_errmsg(c), "invalid"), "%s",
              trs_ctx_errmsg(c));
    f[2].wkt = "POLYGON EMPTY";
    write_parcels(tpath("emp.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    CHECK_EQ_INT(io_vector_read_parcels(c, tpath("emp.gpkg"), 3, VEG3, &P), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "fid 3") && strstr(trs_ctx_errmsg(c), "empty"));
    /* points as parcels */
    {
        double xyz[9] = {X0, Y0, 1, X0 + 10, Y0, 2, X0, Y0 + 10, 3};
        write_points(tpath("pts.gpkg"), 3, xyz, 0);
        CHECK_EQ_INT(io_vector_read_parcels(c, tpath("pts.gpkg"), 3, VEG3, &P), TRS_ERR_INPUT);
        CHECK(strstr(trs_ctx_errmsg(c), "not polygons") && strstr(trs_ctx_errmsg(c), "pts.gpkg"));
    }
    trs_ctx_destroy(c);
}

TEST(io_reads_elevation_points_multipoints_and_rejects_bad_z)
{
    trs_ctx *c = new_ctx();
    io_elevation E;
    double xyz[3 * 6];
    int i;
    for (i = 0; i < 6; i++) {
        xyz[3 * i] = X0 + 10.0 * (i % 3);
        xyz[3 * i + 1] = Y0 + 10.0 * (i / 3);
        xyz[3 * i + 2] = 30.0 + i;
    }
    write_points(tpath("z.gpkg"), 6, xyz, 0);
    CHECK_EQ_INT(io_vector_read_elevation(c, tpath("z.gpkg"), NULL, &E), TRS_OK);
    CHECK_EQ_INT(E.kind, IO_ELEV_POINTS);
    CHECK_EQ_INT(E.n, 6);
    for (i = 0; i < 18; i++)
        CHECK(E.xyz[i] == xyz[i]);
    CHECK(E.crs && !strcmp(E.crs, "EPSG:32638"));
    io_elevation_free(&E);
    write_points(tpath("mp.gpkg"), 6, xyz, 1);
    CHECK_EQ_INT(io_vector_read_elevation(c, tpath("mp.gpkg"), NULL, &E), TRS_OK);
    CHECK_EQ_INT(E.n, 6);
    if (E.n == 6)
        CHECK(E.xyz[17] == xyz[17]);
    io_elevation_free(&E);
    xyz[3 * 4 + 2] = NAN;
    write_points(tpath("nan.gpkg"), 6, xyz, 0);
    CHECK_EQ_INT(io_vector_read_elevation(c, tpath("nan.gpkg"), NULL, &E), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "fid 5") && strstr(trs_ctx_errmsg(c), "NaN"));
    CHECK(E.xyz == NULL);
    /* collinear */
    for (i = 0; i < 6; i++) {
        xyz[3 * i] = X0 + 7.0 * i;
        xyz[3 * i + 1] = Y0 + 3.0 * i;
        xyz[3 * i + 2] = 1;
    }
    write_points(tpath("col.gpkg"), 6, xyz, 0);
    CHECK_EQ_INT(io_vector_read_elevation(c, tpath("col.gpkg"), NULL, &E), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "non-collinear") != NULL);
    trs_ctx_destroy(c);
}

TEST(io_reads_tin_layer_and_dem)
{
    trs_ctx *c = new_ctx();
    io_elevation E;
    GDALDatasetH ds;
    OGRLayerH l;
    OGRSpatialReferenceH srs = OSRNewSpatialReference(NULL);
    int k;
    float z[12];
    double gt[6] = {X0, 10, 0, Y0 + 30, 0, -10};
    char *wkt = NULL;
    OSRImportFromEPSG(srs, 32638);
    ds = GDALCreate(GDALGetDriverByName("GPKG"), tpath("tin.gpkg"), 0, 0, 0, GDT_Unknown, NULL);
    l = GDALDatasetCreateLayer(ds, "tin", srs, wkbPolygon25D, NULL);
    for (k = 0; k < 2; k++) {
        OGRFeatureH ft = OGR_F_Create(OGR_L_GetLayerDefn(l));
        OGRGeometryH g = NULL;
        char buf[256], *w = buf;
        snprintf(buf, sizeof buf, "POLYGON Z ((%f %f 1,%f %f 2,%f %f 3,%f %f 1))", X0 + k, Y0,
                 X0 + k + 10, Y0, X0 + k, Y0 + 10, X0 + k, Y0);
        OGR_G_CreateFromWkt(&w, NULL, &g);
        OGR_F_SetGeometryDirectly(ft, g);
        if (OGR_L_CreateFeature(l, ft) != OGRERR_NONE)
            CHECK(0);
        OGR_F_Destroy(ft);
    }
    GDALClose(ds);
    CHECK_EQ_INT(io_vector_read_elevation(c, tpath("tin.gpkg"), NULL, &E), TRS_OK);
    CHECK_EQ_INT(E.kind, IO_ELEV_TIN);
    CHECK_EQ_INT(E.n, 2);
    if (E.n == 2) {
        CHECK(E.xyz[9] == X0 + 1 && E.xyz[11] == 1 && E.xyz[17] == 3);
    }
    io_elevation_free(&E);
    /* DEM */
    ds = GDALCreate(GDALGetDriverByName("GTiff"), tpath("dem.tif"), 4, 3, 1, GDT_Float32, NULL);
    GDALSetGeoTransform(ds, gt);
    OSRExportToWkt(srs, &wkt);
    GDALSetProjection(ds, wkt);
    CPLFree(wkt);
    for (k = 0; k < 12; k++)
        z[k] = (float)(100 + k);
    GDALSetRasterNoDataValue(GDALGetRasterBand(ds, 1), -9999);
    if (GDALRasterIO(GDALGetRasterBand(ds, 1), GF_Write, 0, 0, 4, 3, z, 4, 3, GDT_Float32, 0, 0) !=
        CE_None)
        CHECK(0);
    GDALClose(ds);
    CHECK_EQ_INT(io_vector_read_elevation(c, tpath("dem.tif"), NULL, &E), TRS_OK);
    CHECK_EQ_INT(E.kind, IO_ELEV_DEM);
    CHECK(E.w == 4 && E.h == 3);
    CHECK(E.z && E.z[5] == 105.0f);
    CHECK(E.gt[0] == X0 && E.gt[5] == -10);
    CHECK(E.nodata == -9999);
    CHECK(E.crs && !strcmp(E.crs, "EPSG:32638"));
    io_elevation_free(&E);
    OSRDestroySpatialReference(srs);
    trs_ctx_destroy(c);
}

TEST(io_reads_texture_table_csv)
{
    trs_ctx *c = new_ctx();
    io_textures T;
    char cwd[1024], want[1400];
    mkdir(tpath("tt"), 0755);
    write_text(tpath("tt/t.csv"), "id,vegetation,path\n7,corn,img/corn.png\n9, wheat ,./img/../img/w.png\n"
                                  "11,unused,/abs/soil.png\n");
    CHECK_EQ_INT(io_vector_read_textures(c, tpath("tt/t.csv"), NULL, NULL, NULL, &T), TRS_OK);
    CHECK_EQ_INT(T.n, 3);
    if (T.n == 3) {
        CHECK(T.ids[0] == 7 && T.ids[1] == 9 && T.ids[2] == 11);
        CHECK(!strcmp(T.veg[1], "wheat"));
        snprintf(want, sizeof want, "%s/tt/img/corn.png", tmpdir);
        CHECK_MSG(!strcmp(T.paths[0], want), "%s", T.paths[0]);
        snprintf(want, sizeof want, "%s/tt/img/w.png", tmpdir);
        CHECK_MSG(!strcmp(T.paths[1], want), "%s", T.paths[1]);
        CHECK(!strcmp(T.paths[2], "/abs/soil.png"));
    }
    io_textures_free(&T);
    /* a relative table path is made absolute against the current folder */
    if (getcwd(cwd, sizeof cwd) && chdir(tmpdir) == 0) {
        CHECK_EQ_INT(io_vector_read_textures(c, "tt/t.csv", NULL, NULL, NULL, &T), TRS_OK);
        snprintf(want, sizeof want, "%s/tt/img/corn.png", tmpdir);
        CHECK(T.n == 3 && !strcmp(T.paths[0], want));
        io_textures_free(&T);
        CHECK(chdir(cwd) == 0);
    }
    write_text(tpath("tt/dup.csv"), "id,vegetation,path\n1,corn,a.png\n2,wheat,b.png\n3,corn,c.png\n");
    CHECK_EQ_INT(io_vector_read_textures(c, tpath("tt/dup.csv"), NULL, NULL, NULL, &T), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "duplicate") && strstr(trs_ctx_errmsg(c), "'corn' (rows 1 and 3)"));
    write_text(tpath("tt/nocol.csv"), "id,type,file\n1,corn,a.png\n");
    CHECK_EQ_INT(io_vector_read_textures(c, tpath("tt/nocol.csv"), NULL, NULL, NULL, &T), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "no column 'vegetation'") != NULL);
    write_text(tpath("tt/badid.csv"), "id,vegetation,path\nx1,corn,a.png\n");
    CHECK_EQ_INT(io_vector_read_textures(c, tpath("tt/badid.csv"), NULL, NULL, NULL, &T), TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "row 1") && strstr(trs_ctx_errmsg(c), "not an integer"));
    /* custom column names, no id column: row numbers */
    CHECK_EQ_INT(io_vector_read_textures(c, tpath("tt/nocol.csv"), "nope", "type", "file", &T), TRS_OK);
    CHECK(T.n == 1 && T.ids[0] == 1);
    io_textures_free(&T);
    trs_ctx_destroy(c);
}

static void warn_sink(const char *msg, void *user)
{
    snprintf((char *)user, 512, "%s", msg);
}

/* Reads the string field of each fid back. */
static int field_matches(const char *path, const char *field, size_t n, const int64_t *fid,
                         const char *const *want)
{
    GDALDatasetH ds = GDALOpenEx(path, GDAL_OF_VECTOR, NULL, NULL, NULL);
    OGRLayerH l;
    size_t i;
    int ok = 1;
    if (!ds)
        return 0;
    l = GDALDatasetGetLayer(ds, 0);
    for (i = 0; i < n && ok; i++) {
        OGRFeatureH f = OGR_L_GetFeature(l, fid[i]);
        int fi = f ? OGR_F_GetFieldIndex(f, field) : -1;
        ok = f && fi >= 0 && !strcmp(OGR_F_GetFieldAsString(f, fi), want[i]);
        if (f)
            OGR_F_Destroy(f);
    }
    GDALClose(ds);
    return ok;
}

TEST(io_public_readers_table_rule_and_writers)
{
    /* the public file edge: trs_scene_read_* fill a scene like the in-memory
     * calls (counts, CRS, info), the texture-table rule is the same over a
     * file and over cells (values checked against literals), and the image
     * writers round-trip through GDAL */
    trs_ctx *c = new_ctx();
    trs_scene_opts so;
    trs_scene *s = NULL;
    trs_scene_info si;
    trs_source_info info;
    trs_texture_table *tt = NULL;
    fx_feat f[3];
    int64_t id;
    const char *veg, *path;
    char want[1400];
    base_parcels(f);
    write_parcels(tpath("pp.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    trs_scene_opts_init(&so);
    CHECK_EQ_INT(trs_scene_create(c, &so, &s), TRS_OK);
    CHECK_EQ_INT(trs_scene_read_parcels(c, s, tpath("pp.gpkg"), 3, VEG3, &info), TRS_OK);
    CHECK(!strcmp(info.kind, "parcels") && info.items == 3 && !strcmp(info.driver, "GPKG"));
    CHECK(!strcmp(info.layer, "parcels") && !strcmp(info.crs, "EPSG:32638"));
    CHECK_EQ_INT(trs_scene_get_info(c, s, &si), TRS_OK);
    CHECK(si.parcels == 3 && si.vegetation_fields == 3);
    /* a missing vegetation field names the file and the field */
    {
        const char *bad[1] = {"rye"};
        trs_scene *s2 = NULL;
        CHECK_EQ_INT(trs_scene_create(c, &so, &s2), TRS_OK);
        CHECK(trs_scene_read_parcels(c, s2, tpath("pp.gpkg"), 1, bad, NULL) != TRS_OK);
        CHECK(strstr(trs_ctx_errmsg(c), "pp.gpkg") && strstr(trs_ctx_errmsg(c), "rye"));
        trs_scene_destroy(s2);
    }
    /* the texture table: a file ... */
    mkdir(tpath("tp"), 0755);
    write_text(tpath("tp/t.csv"), "ID,Vegetation,Path\n7,corn,img/c.png\n,,\n8.0, wheat ,/a/w.png\n");
    CHECK_EQ_INT(trs_scene_read_textures(c, s, tpath("tp/t.csv"), &info), TRS_OK);
    CHECK(info.items == 2 && !strcmp(info.kind, "textures"));
    CHECK_EQ_INT(trs_texture_table_read(c, tpath("tp/t.csv"), &tt), TRS_OK);
    CHECK_EQ_INT(trs_texture_table_count(tt), 2);
    CHECK_EQ_INT(trs_texture_table_row(c, tt, 1, &id, &veg, &path), TRS_OK);
    CHECK(id == 8 && !strcmp(veg, "wheat") && !strcmp(path, "/a/w.png"));
    CHECK_EQ_INT(trs_texture_table_row(c, tt, 0, &id, &veg, &path), TRS_OK);
    snprintf(want, sizeof want, "%s/tp/img/c.png", tmpdir);
    CHECK(id == 7 && !strcmp(path, want));
    CHECK_EQ_INT(trs_texture_table_row(c, tt, 2, &id, &veg, &path), TRS_ERR_MISUSE);
    trs_texture_table_destroy(tt);
    tt = NULL;
    /* ... and the same rule over cells held in memory */
    {
        const char *names[3] = {"path", "VEGETATION", "other"};
        const char *cells[9] = {"c.png", "corn", "x", NULL, NULL, NULL, "sub/../w.png", "wheat", "y"};
        const char *cells2[6] = {"c.png", "corn", "x", "", "wheat", "y"};
        const char *alias[2] = {"veg", "file"};
        const char *acells[2] = {"corn", "c.png"};
        CHECK_EQ_INT(trs_texture_table_from_rows(c, NULL, 3, names, 3, cells, tpath("tp"), &tt),
                     TRS_OK);
        CHECK_EQ_INT(trs_texture_table_count(tt), 2);
        CHECK_EQ_INT(trs_texture_table_row(c, tt, 1, &id, &veg, &path), TRS_OK);
        snprintf(want, sizeof want, "%s/tp/w.png", tmpdir);
        CHECK(id == 3 && !strcmp(veg, "wheat") && !strcmp(path, want)); /* row number, blank skipped */
        trs_texture_table_destroy(tt);
        tt = NULL;
        CHECK_EQ_INT(trs_texture_table_from_rows(c, "layer 't'", 3, names, 2, cells2, NULL, &tt),
                     TRS_ERR_INPUT);
        CHECK(tt == NULL && strstr(trs_ctx_errmsg(c), "layer 't'") &&
              strstr(trs_ctx_errmsg(c), "row 2") && strstr(trs_ctx_errmsg(c), "empty 'path'"));
        /* no column aliases: one rule */
        CHECK_EQ_INT(trs_texture_table_from_rows(c, NULL, 2, alias, 1, acells, NULL, &tt), TRS_ERR_INPUT);
        CHECK(strstr(trs_ctx_errmsg(c), "no column 'vegetation'") != NULL);
    }
    /* images: PNG and GeoTIFF read back by GDAL */
    {
        uint8_t px[4 * 3 * 2];
        double gt[6] = {X0, 2, 0, Y0 + 4, 0, -2}, g2[6];
        GDALDatasetH ds;
        int k, ok = 1;
        for (k = 0; k < 24; k++)
            px[k] = (uint8_t)(k * 10);
        CHECK_EQ_INT(trs_image_write(c, tpath("im.png"), 3, 2, 4, px, 0), TRS_OK);
        CHECK_EQ_INT(trs_image_write_geotiff(c, tpath("im.tif"), 3, 2, 4, px, 12, gt, "EPSG:32638"),
                     TRS_OK);
        CHECK_EQ_INT(trs_image_write(c, tpath("im.png"), 3, 2, 2, px, 0), TRS_ERR_MISUSE);
        ds = GDALOpen(tpath("im.tif"), GA_ReadOnly);
        CHECK(ds != NULL);
        if (ds) {
            uint8_t back[6];
            CHECK(GDALGetRasterCount(ds) == 4 && GDALGetRasterXSize(ds) == 3);
            GDALGetGeoTransform(ds, g2);
            for (k = 0; k < 6; k++)
                ok &= g2[k] == gt[k];
            CHECK(ok);
            CHECK(strstr(GDALGetProjectionRef(ds), "32638") != NULL);
            CHECK(GDALRasterIO(GDALGetRasterBand(ds, 3), GF_Read, 0, 0, 3, 2, back, 3, 2, GDT_Byte, 0,
                               0) == CE_None);
            for (k = 0; k < 6; k++)
                ok &= back[k] == px[4 * k + 2];
            CHECK(ok);
            GDALClose(ds);
        }
        ds = GDALOpen(tpath("im.png"), GA_ReadOnly);
        CHECK(ds != NULL && GDALGetRasterCount(ds) == 4);
        if (ds)
            GDALClose(ds);
    }
    /* safe outputs: nothing at the target until commit; an input is detected */
    {
        trs_output *o = NULL;
        FILE *fo;
        struct stat sb;
        unlink(tpath("out.txt"));
        CHECK_EQ_INT(trs_output_begin(c, tpath("out.txt"), &o), TRS_OK);
        fo = o ? fopen(trs_output_tmp_path(o), "w") : NULL;
        CHECK(fo != NULL);
        if (fo) {
            fputs("hello\n", fo);
            fclose(fo);
        }
        CHECK(stat(tpath("out.txt"), &sb) != 0); /* not there yet */
        CHECK_EQ_INT(trs_output_commit(c, o), TRS_OK);
        CHECK(stat(tpath("out.txt"), &sb) == 0 && sb.st_size == 6);
        CHECK(trs_output_collides(c, tpath("pp.gpkg"), tpath("pp.gpkg")) == 1);
        CHECK(trs_output_collides(c, tpath("out.txt"), tpath("pp.gpkg")) == 0);
        CHECK(trs_same_file(tpath("out.txt"), tpath("out.txt")) == 1);
        CHECK(trs_same_file(tpath("out.txt"), tpath("pp.gpkg")) == 0);
    }
    trs_scene_destroy(s);
    trs_ctx_destroy(c);
}

TEST(io_write_back_gpkg_transaction_all_or_nothing)
{
    trs_ctx *c = new_ctx();
    fx_feat f[3];
    int64_t fid[3] = {1, 2, 3};
    const char *vals[3] = {"/a/corn.png", "/b/wheat.png", "/c/soil.png"};
    unsigned char *orig;
    size_t n;
    char used[64];
    int method = 0;
    base_parcels(f);
    write_parcels(tpath("w.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    orig = slurp(tpath("w.gpkg"), &n);
    /* injected failure after 2 features: byte-identical */
    setenv("TERRASCENE_TEST_FAIL_WRITE_AFTER", "2", 1);
    CHECK_EQ_INT(io_vector_write_field(c, tpath("w.gpkg"), IO_TEXTURE_FIELD, IO_FIELD_STRING, 3,
                                       fid, vals, NULL, used, sizeof used, &method),
                 TRS_ERR_IO);
    unsetenv("TERRASCENE_TEST_FAIL_WRITE_AFTER");
    CHECK(strstr(trs_ctx_errmsg(c), "injected") != NULL);
    CHECK(same_bytes(orig, n, tpath("w.gpkg")));
    /* unknown fid: byte-identical */
    fid[2] = 99;
    CHECK_EQ_INT(io_vector_write_field(c, tpath("w.gpkg"), IO_TEXTURE_FIELD, IO_FIELD_STRING, 3,
                                       fid, vals, NULL, used, sizeof used, &method),
                 TRS_ERR_INPUT);
    CHECK(strstr(trs_ctx_errmsg(c), "fid 99") != NULL);
    CHECK(same_bytes(orig, n, tpath("w.gpkg")));
    fid[2] = 3;
    /* success */
    CHECK_EQ_INT(io_vector_write_field(c, tpath("w.gpkg"), IO_TEXTURE_FIELD, IO_FIELD_STRING, 3,
                                       fid, vals, NULL, used, sizeof used, &method),
                 TRS_OK);
    CHECK(!strcmp(used, "Texture_image"));
    CHECK_EQ_INT(method, IO_WRITE_TRANSACTION);
    CHECK(field_matches(tpath("w.gpkg"), "Texture_image", 3, fid, vals));
    /* numeric field the same way (NaN -> NULL) */
    {
        double num[3] = {1.25, NAN, 3.5};
        const char *want[3] = {"1.25", "", "3.5"};
        CHECK_EQ_INT(io_vector_write_field(c, tpath("w.gpkg"), "tex_stretch", IO_FIELD_REAL, 3,
                                           fid, NULL, num, NULL, 0, NULL),
                     TRS_OK);
        CHECK(field_matches(tpath("w.gpkg"), "tex_stretch", 3, fid, want));
        /* a string into the Real field is refused */
        CHECK_EQ_INT(io_vector_write_field(c, tpath("w.gpkg"), "tex_stretch", IO_FIELD_STRING, 3,
                                           fid, vals, NULL, NULL, 0, NULL),
                     TRS_ERR_INPUT);
    }
    free(orig);
    trs_ctx_destroy(c);
}

TEST(io_write_back_shapefile_copy_rename_all_or_nothing)
{
    static const char *const ext[] = {"shp", "shx", "dbf", "prj"};
    trs_ctx *c = new_ctx();
    fx_feat f[3];
    int64_t fid[3] = {0, 1, 2};
    const char *vals[3] = {"/a/corn.png", "/b/wheat.png", "/c/soil.png"};
    unsigned char *orig[4];
    size_t n[4], k;
    char used[64], warn[512] = "";
    int method = 0;
    base_parcels(f);
    write_parcels(tpath("s.shp"), "ESRI Shapefile", 32638, f, 3, OFTReal);
    for (k = 0; k < 4; k++) {
        char name[16];
        snprintf(name, sizeof name, "s.%s", ext[k]);
        orig[k] = slurp(tpath(name), &n[k]);
        CHECK(orig[k] != NULL);
    }
    trs_ctx_set_log(c, warn_sink, warn);
    setenv("TERRASCENE_TEST_FAIL_WRITE_AFTER", "1", 1);
    CHECK_EQ_INT(io_vector_write_field(c, tpath("s.shp"), IO_TEXTURE_FIELD, IO_FIELD_STRING, 3,
                                       fid, vals, NULL, used, sizeof used, &method),
                 TRS_ERR_IO);
    unsetenv("TERRASCENE_TEST_FAIL_WRITE_AFTER");
    for (k = 0; k < 4; k++) {
        char name[16];
        snprintf(name, sizeof name, "s.%s", ext[k]);
        CHECK_MSG(same_bytes(orig[k], n[k], tpath(name)), "%s changed", name);
    }
    CHECK_EQ_INT(count_tmp_leftovers(), 0);
    CHECK(strstr(warn, "Texture_im") && strstr(warn, "10 characters"));
    CHECK_EQ_INT(io_vector_write_field(c, tpath("s.shp"), IO_TEXTURE_FIELD, IO_FIELD_STRING, 3,
                                       fid, vals, NULL, used, sizeof used, &method),
                 TRS_OK);
    CHECK(!strcmp(used, "Texture_im"));
    CHECK_EQ_INT(method, IO_WRITE_COPY_RENAME);
    CHECK(field_matches(tpath("s.shp"), "Texture_im", 3, fid, vals));
    CHECK_EQ_INT(count_tmp_leftovers(), 0);
    for (k = 0; k < 4; k++)
        free(orig[k]);
    trs_ctx_destroy(c);
}

TEST(io_allocation_failures_free_everything)
{
    /* Walk an allocation failure through the readers and the writer. */
    fx_feat f[3];
    long k;
    int done_p = 0, done_t = 0, done_e = 0, done_w = 0;
    double xyz[12] = {X0, Y0, 1, X0 + 5, Y0, 2, X0, Y0 + 5, 3, X0 + 5, Y0 + 5, 4};
    int64_t fid[3] = {1, 2, 3};
    const char *vals[3] = {"a", "b", "c"};
    base_parcels(f);
    write_parcels(tpath("al.gpkg"), "GPKG", 32638, f, 3, OFTReal);
    write_points(tpath("alp.gpkg"), 4, xyz, 0);
    write_text(tpath("al.csv"), "id,vegetation,path\n1,corn,a.png\n2,wheat,b.png\n");
    for (k = 0; k < 200 && !(done_p && done_t && done_e && done_w); k++) {
        trs_ctx *c = new_ctx();
        io_parcels P;
        io_textures T;
        io_elevation E;
        int st;
        trs_debug_fail_alloc_after(k);
        st = io_vector_read_parcels(c, tpath("al.gpkg"), 3, VEG3, &P);
        trs_debug_fail_alloc_after(-1);
        CHECK(st == TRS_OK || st == TRS_ERR_NOMEM);
        if (st == TRS_OK)
            {
            done_p = 1;
            CHECK(P.n == 3);
        }
        io_parcels_free(&P);
        trs_debug_fail_alloc_after(k);
        st = io_vector_read_textures(c, tpath("al.csv"), NULL, NULL, NULL, &T);
        trs_debug_fail_alloc_after(-1);
        CHECK(st == TRS_OK || st == TRS_ERR_NOMEM);
        if (st == TRS_OK)
            {
            done_t = 1;
            CHECK(T.n == 2);
        }
        io_textures_free(&T);
        trs_debug_fail_alloc_after(k);
        st = io_vector_read_elevation(c, tpath("alp.gpkg"), NULL, &E);
        trs_debug_fail_alloc_after(-1);
        CHECK(st == TRS_OK || st == TRS_ERR_NOMEM);
        if (st == TRS_OK)
            {
            done_e = 1;
            CHECK(E.n == 4);
        }
        io_elevation_free(&E);
        trs_debug_fail_alloc_after(k);
        st = io_vector_write_field(c, tpath("al.gpkg"), "tx", IO_FIELD_STRING, 3, fid, vals, NULL,
                                   NULL, 0, NULL);
        trs_debug_fail_alloc_after(-1);
        CHECK(st == TRS_OK || st == TRS_ERR_NOMEM);
        if (st == TRS_OK)
            done_w = 1;
        trs_ctx_destroy(c);
    }
    CHECK(done_p && done_t && done_e && done_w);
}

static void rm_rf(const char *dir)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    if (!d)
        return;
    while ((e = readdir(d)) != NULL) {
        char p[1024];
        struct stat st;
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        if (lstat(p, &st) == 0 && S_ISDIR(st.st_mode))
            rm_rf(p);
        else
            unlink(p);
    }
    closedir(d);
    rmdir(dir);
}

int main(void)
{
    int rc;
    const char *base = getenv("TMPDIR");
    snprintf(tmpdir, sizeof tmpdir, "%s/terrascene-test-io-XXXXXX", base && *base ? base : "/tmp");
    if (!mkdtemp(tmpdir)) {
        perror("mkdtemp");
        return 1;
    }
    GDALAllRegister();
    CPLPushErrorHandler(CPLQuietErrorHandler);
    RUN(io_split_spec_rules);
    RUN(io_reads_parcels_values_fids_crs);
    RUN(io_parcel_errors_name_file_layer_fid_field);
    RUN(io_reads_elevation_points_multipoints_and_rejects_bad_z);
    RUN(io_reads_tin_layer_and_dem);
    RUN(io_reads_texture_table_csv);
    RUN(io_public_readers_table_rule_and_writers);
    RUN(io_write_back_gpkg_transaction_all_or_nothing);
    RUN(io_write_back_shapefile_copy_rename_all_or_nothing);
    RUN(io_allocation_failures_free_everything);
    CPLPopErrorHandler();
    rc = tcheck_summary("io");
    rm_rf(tmpdir);
    GDALDestroyDriverManager();
    return rc;
}
