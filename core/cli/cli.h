/* cli.h - shared pieces of the terrascene command-line tool.
 * GPL-2.0-or-later.
 *
 * Each command lives in cmd_<name>.c and has the signature
 *   int cmd_<name>(int argc, char **argv);   (argv[0] is the command name)
 * returning the process exit status (0 ok, 1 failure, 2 usage error).
 * Its options are one table of cli_opt rows parsed by cli_opt_parse
 * (cli_opt.h), which also knows the common input options below.
 * JSON goes to stdout as one object; messages go to stderr. */
#ifndef TRS_CLI_H
#define TRS_CLI_H

#include "terrascene.h"
#include <stdio.h>

/* Common input options (cli_opt.c's rows parse them, cli_opt_parse; see
 * cli_input_help). */
typedef struct cli_inputs {
    const char *parcels;     /* --parcels PATH[:LAYER] */
    const char *veg;         /* --veg corn,wheat,barley,unused */
    const char *elevation;   /* --elevation PATH[:LAYER] (points, TIN layer or DEM raster) */
    const char *z_field;     /* --z-field NAME */
    const char *textures;    /* --textures PATH[:LAYER] */
    const char *crs;         /* --crs EPSG:n */
    const char *assume_crs;  /* --assume-crs EPSG:n */
    double z_scale;          /* --z-scale */
    const char *unused_type; /* --unused-type NAME (default unused) */
    const char *texture_field; /* --texture-field NAME (default Texture_image) */
    int quiet;               /* --quiet: no progress on stderr */
    int threads;             /* --threads N (0 = all cores) */
} cli_inputs;

void cli_inputs_init(cli_inputs *in);
/** Help text of the common input options (for each command's --help). */
const char *cli_input_help(void);

/* What cli_load_scene must load besides the parcels. */
#define CLI_NEED_ELEVATION 1u
#define CLI_NEED_TEXTURES 2u
/* The command uses no geometry (select): parcels without a CRS are read in
 * a local metric frame instead of being refused (unless other layers need
 * reprojecting to them). */
#define CLI_CRS_OPTIONAL 4u

/** Read the inputs named in @p in from files (GDAL/OGR) into a new scene.
 *  On failure prints "terrascene: <message>" to stderr and returns non-zero. */
int cli_load_scene(trs_ctx *ctx, const cli_inputs *in, unsigned need, trs_scene **out);

/** What cli_load_scene_ex read (for reports such as `info`). */
typedef struct cli_sources {
    char parcels_layer[256];   /* layer name as opened */
    char parcels_driver[64];   /* GDAL driver short name */
    char parcels_crs[256];     /* the layer's own CRS ("" if none; WKT cut) */
    const char *elevation_kind; /* "points", "tin", "dem" or NULL */
    size_t elevation_items;    /* points / triangles / cells read */
} cli_sources;

/** cli_load_scene that also fills @p src (may be NULL). */
int cli_load_scene_ex(trs_ctx *ctx, const cli_inputs *in, unsigned need, trs_scene **out,
                      cli_sources *src);

/** "" or, once per process when the parcel layer counts its fids from 0
 *  and @p msg names a fid, a sentence to append saying how such fids relate
 *  to QGIS's attribute-table rows. */
const char *cli_fid_note(const char *msg);

/** Print "terrascene COMMAND: message" to stderr (printf-style). */
void cli_error(const char *cmd, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/** A progress callback printing to stderr (unless quiet). */
int cli_progress(double fraction, const char *stage, void *user);
/** A warning sink printing "terrascene: warning: ..." to stderr. */
void cli_log(const char *msg, void *user);

/** Split a comma-separated list (items trimmed; an empty item is an
 *  error): 0 ok, -1 out of memory, -2 empty item.  Free with
 *  cli_free_list. */
int cli_split_list(const char *s, char ***items, size_t *n);
void cli_free_list(char **items, size_t n);

/** Parse a texture scale "fit" or "metric[:METRES]" (the --scale option of
 *  flatten, render and compare): sets *scale (enum trs_uv_scale) and, when
 *  METRES is given, *metres.  Prints "terrascene CMD: ..." and returns -1 on a
 *  bad value, 0 on success. */
int cli_parse_scale(const char *cmd, const char *v, int *scale, double *metres);

/** The build options of the commands that run the stages (render, build,
 *  export): texture scale, ARAP cap, DEM tolerance, mixed crops.
 *  cli_stage_opts_init: the library's defaults (refine -1, dem_tolerance
 *  NaN: not given). */
typedef struct cli_stage_opts {
    int uv_scale;           /* enum trs_uv_scale */
    double uv_metres;       /* > 0: metres per texture repeat (metric scale) */
    int refine;             /* >= 0: ARAP iteration cap */
    double dem_tolerance;   /* finite: the DEM triangulation's vertical error */
    int mix;                /* enum trs_mix */
} cli_stage_opts;
void cli_stage_opts_init(cli_stage_opts *o);
/** The library options @p o and @p in stand for (each struct initialised
 *  with the library's defaults first). */
void cli_stage_resolve(const cli_inputs *in, const cli_stage_opts *o, trs_select_opts *so,
                       trs_flatten_opts *fo, trs_tin_opts *to);

/** Run the stages a command needs on @p scene with the library's stage
 *  runner (selection when the inputs name a texture table, TIN, the
 *  mappings in @p methods, the render state when @p prepare), progress on
 *  stderr unless quiet.  Prints "terrascene CMD: <message>" and returns 1 on
 *  failure, 0 on success. */
int cli_run_stages(const char *cmd, trs_ctx *ctx, trs_scene *scene, const cli_inputs *in,
                   const cli_stage_opts *o, unsigned methods, int prepare);

/** JSON helpers: write a string with escapes, a double (null for NaN/inf). */
void cli_json_str(FILE *f, const char *s);
void cli_json_num(FILE *f, double v);

#endif
