/* cmd_geodesic.c - `terrascene geodesic --mesh M.obj --source I`: fast-marching
 * distances on an OBJ mesh from one vertex, one number per line (vertex
 * order of the file), nothing else on stdout.  GPL-2.0-or-later. */
#include "cli_opt.h"
#include "objload.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static void geodesic_help(const cli_opt *opts)
{
    fputs("usage: terrascene geodesic --mesh MESH.obj --source I [--subdivide K] [--threads N]\n"
          "                           [--solver point|planar]\n"
          "\n"
          "Geodesic (along the surface) distance from vertex I (0-based, OBJ order) to\n"
          "every vertex of a triangle mesh, by fast marching (Kimmel-Sethian, with\n"
          "obtuse triangles split by unfolding).  Prints exactly one number per line,\n"
          "one line per vertex, in the file's vertex order (metres, or the OBJ's\n"
          "units); 'inf' for vertices not connected to the source.  Polygons are\n"
          "fan-triangulated; vt, vn, groups and materials are ignored.\n"
          "\n",
          stdout);
    cli_opt_help(stdout, opts, 18);
    fputs("  -h, --help      this help\n",
          stdout);
}

int cmd_geodesic(int argc, char **argv)
{
    const char *mesh = NULL;
    int src = 0, threads = 0, sub = -1, solver = TRS_GEODESIC_POINT;
    int have_src = 0, rc;
    obj_mesh om;
    char err[1024];
    trs_ctx *ctx = NULL;
    trs_geodesic_opts go;
    double *dist = NULL;
    int32_t s32;
    size_t v;
    {
        static const int solvers[] = {TRS_GEODESIC_POINT, TRS_GEODESIC_PLANAR};
        cli_opt opts[] = {
            CLI_STR("--mesh", NULL, &mesh, "an OBJ path",
                    CLI_HELP("--mesh PATH", "Wavefront OBJ file (v and f lines are used)")),
            CLI_INT(
                "--source", &src, -2147483647.0 - 1.0, 2147483647.0, "vertex index, negative: from the end",
                CLI_HELP("--source I", "source vertex index, 0-based (negative: from the end, -1 = last)")),
            CLI_INT("--subdivide", &sub, 1, 16, "K x K split of every triangle",
                    CLI_HELP("--subdivide K",
                             "run on the mesh with every triangle split linearly K x K (the\n"
                             "same polyhedral surface; distances are read at the input\n"
                             "vertices): fast marching then converges to the exact\n"
                             "polyhedral geodesics (steep terrain test: mean error 0.32%\n"
                             "at K = 1, 0.09% at K = 3).  Default 3 (2 above 200,000\n"
                             "vertices, 1 above 2,000,000); 1 = the plain input mesh, as\n"
                             "the flattening stage uses it")),
            CLI_INT("--threads", &threads, 0, 1024, "worker threads, 0 = all cores",
                    CLI_HELP("--threads N", "worker threads for building the mesh")),
            CLI_ENUM("--solver", &solver, "point|planar", solvers,
                     CLI_HELP("--solver S", "local update: 'point' (default; circular front from a virtual\n"
                                            "point source) or 'planar' (Kimmel-Sethian planar front)")),
            CLI_END,
        };
        rc = cli_opt_parse("geodesic", opts, NULL, argc, argv, geodesic_help);
        if (rc)
            return rc == 1 ? 0 : rc;
        have_src = cli_opt_find(opts, "--source")->given != 0;
    }
    if (!mesh || !have_src) {
        cli_error("geodesic", "--mesh and --source are required (terrascene geodesic --help)");
        return 2;
    }
    rc = obj_load(mesh, &om, err, sizeof err);
    if (rc) {
        cli_error("geodesic", "%s", err);
        return 1;
    }
    if (src < 0)
        src += (int)om.nv;
    if (src < 0 || (size_t)src >= om.nv) {
        cli_error("geodesic", "--source %d out of range (%zu vertices in %s)", src, om.nv, mesh);
        obj_mesh_free(&om);
        return 2;
    }
    s32 = (int32_t)src;
    rc = trs_ctx_create(&ctx);
    if (!rc && threads > 0)
        rc = trs_ctx_set_threads(ctx, threads);
    trs_geodesic_opts_init(&go);
    go.solver = solver;
    go.subdivide = sub < 0 ? 0 : sub; /* 0: by size */
    if (!rc) {
        dist = malloc(om.nv * sizeof *dist);
        if (!dist)
            rc = TRS_ERR_NOMEM;
    }
    if (!rc)
        rc = trs_geodesic_ex(ctx, om.nv, om.xyz, om.nt, om.tri, 1, &s32, &go, dist);
    if (rc) {
        cli_error("geodesic", "%s: %s", mesh, ctx && trs_ctx_errmsg(ctx)[0] ? trs_ctx_errmsg(ctx)
                                                                          : trs_errstr(rc));
    } else {
        for (v = 0; v < om.nv; v++) {
            if (isinf(dist[v]))
                fputs("inf\n", stdout);
            else
                printf("%.17g\n", dist[v]);
        }
        if (fflush(stdout) != 0 || ferror(stdout)) {
            cli_error("geodesic", "cannot write the distances: %s", strerror(errno));
            rc = TRS_ERR_IO;
        }
    }
    free(dist);
    trs_ctx_destroy(ctx);
    obj_mesh_free(&om);
    return rc ? 1 : 0;
}
