/* cgal_arap_ref.cpp - an independent reference for terrascene's surface
 * flattening: CGAL's Surface_mesh_parameterization::ARAP_parameterizer_3
 * (Liu, Zhang, Xu, Gotsman, Gortler 2008, "A local/global approach to mesh
 * parameterization") on a plain OBJ, the way embree_ref wraps Embree.
 * Test and benchmark tool only, never a product dependency.  Used by
 * tests/cli/test_cgal_arap_cli.py and tests/bench/bench_flatten.c.
 *
 *   build/tools/cgal_arap_ref IN.obj OUT.obj [--lambda L] [--iterations N]
 *                             [--tolerance T]
 *
 * IN.obj: `v x y z` and `f` lines (i, i/t, i/t/n, i//n; 1-based or
 * negative = relative); polygons fan-triangulated (corner 0, k, k+1);
 * everything else skipped.  The mesh must be a topological disk (one
 * border), every vertex in a face.  OUT.obj: the same `v` lines in input
 * order, one `vt u v` per vertex (CGAL's uv, in the plane's metres: ARAP
 * keeps lengths), `f a/a b/b c/c` per triangle.  stdout: one JSON object,
 * {"seconds": S, "vertices": N, "triangles": M, "lambda": L,
 * "iterations": I} where S is the time of CGAL's parameterize() call alone
 * (initial LSCM embedding + ARAP iterations; no file I/O).  Defaults are
 * CGAL's own: lambda 1000, 50 iterations, tolerance 1e-6.  Exit status 0,
 * or 1 with a one-line reason on stderr.
 * GPL-2.0-or-later. */
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_parameterization/ARAP_parameterizer_3.h>
#include <CGAL/Surface_mesh_parameterization/Error_code.h>
#include <CGAL/Surface_mesh_parameterization/parameterize.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

typedef CGAL::Simple_cartesian<double> Kernel;
typedef Kernel::Point_2 Point_2;
typedef Kernel::Point_3 Point_3;
typedef CGAL::Surface_mesh<Point_3> Mesh;
typedef boost::graph_traits<Mesh>::vertex_descriptor vertex_descriptor;
typedef boost::graph_traits<Mesh>::halfedge_descriptor halfedge_descriptor;
typedef boost::graph_traits<Mesh>::face_descriptor face_descriptor;
namespace SMP = CGAL::Surface_mesh_parameterization;

static int usage(int rc)
{
    std::fprintf(rc ? stderr : stdout,
                 "usage: cgal_arap_ref IN.obj OUT.obj [--lambda L] [--iterations N] [--tolerance T]\n"
                 "  CGAL ARAP_parameterizer_3 on a disk-like OBJ mesh; writes OUT.obj with one vt per\n"
                 "  vertex and prints {\"seconds\": ..} (CGAL's parameterize() only).\n");
    return rc;
}

/* vertex index of one face corner token (1-based or negative) */
static bool corner(const std::string &tok, long nv, long *out)
{
    char *end = nullptr;
    long i = std::strtol(tok.c_str(), &end, 10);
    if (end == tok.c_str() || (*end && *end != '/'))
        return false;
    if (i < 0)
        i = nv + i;
    else
        i = i - 1;
    if (i < 0 || i >= nv)
        return false;
    *out = i;
    return true;
}

static bool read_obj(const char *path, std::vector<double> &xyz, std::vector<long> &tri, std::string &err)
{
    std::ifstream in(path);
    std::string line;
    long lineno = 0;
    if (!in) {
        err = std::string(path) + ": cannot open: " + std::strerror(errno);
        return false;
    }
    while (std::getline(in, line)) {
        std::istringstream ss(line);
        std::string kw;
        lineno++;
        if (!(ss >> kw))
            continue;
        if (kw == "v") {
            double x, y, z;
            if (!(ss >> x >> y >> z)) {
                err = std::string(path) + ":" + std::to_string(lineno) + ": bad vertex line";
                return false;
            }
            xyz.push_back(x);
            xyz.push_back(y);
            xyz.push_back(z);
        } else if (kw == "f") {
            std::vector<long> c;
            std::string tok;
            long nv = (long)(xyz.size() / 3), k;
            while (ss >> tok) {
                long i;
                if (!corner(tok, nv, &i)) {
                    err = std::string(path) + ":" + std::to_string(lineno) + ": bad face corner '" + tok + "'";
                    return false;
                }
                c.push_back(i);
            }
            if (c.size() < 3) {
                err = std::string(path) + ":" + std::to_string(lineno) + ": face with fewer than 3 corners";
                return false;
            }
            for (k = 1; k + 1 < (long)c.size(); k++) {
                tri.push_back(c[0]);
                tri.push_back(c[(size_t)k]);
                tri.push_back(c[(size_t)k + 1]);
            }
        }
    }
    if (tri.empty()) {
        err = std::string(path) + ": no faces";
        return false;
    }
    return true;
}

int main(int argc, char **argv)
{
    const char *inp = nullptr, *outp = nullptr;
    double lambda = 1000.0, tol = 1e-6;
    long iters = 50;
    int i;
    for (i = 1; i < argc; i++) {
        std::string a = argv[i];
        if (a == "-h" || a == "--help")
            return usage(0);
        if ((a == "--lambda" || a == "--iterations" || a == "--tolerance") && i + 1 < argc) {
            char *end = nullptr;
            double v = std::strtod(argv[++i], &end);
            if (*end || !std::isfinite(v) || v < 0) {
                std::fprintf(stderr, "cgal_arap_ref: %s: '%s' is not a non-negative number\n", a.c_str(), argv[i]);
                return 1;
            }
            if (a == "--lambda")
                lambda = v;
            else if (a == "--tolerance")
                tol = v;
            else
                iters = (long)v;
        } else if (a.size() > 1 && a[0] == '-') {
            std::fprintf(stderr, "cgal_arap_ref: unknown option %s\n", a.c_str());
            return usage(1);
        } else if (!inp) {
            inp = argv[i];
        } else if (!outp) {
            outp = argv[i];
        } else {
            return usage(1);
        }
    }
    if (!inp || !outp)
        return usage(1);
    std::vector<double> xyz;
    std::vector<long> tri;
    std::string err;
    if (!read_obj(inp, xyz, tri, err)) {
        std::fprintf(stderr, "cgal_arap_ref: %s\n", err.c_str());
        return 1;
    }
    size_t nv = xyz.size() / 3, nt = tri.size() / 3, k;
    Mesh sm;
    std::vector<vertex_descriptor> vd(nv);
    for (k = 0; k < nv; k++)
        vd[k] = sm.add_vertex(Point_3(xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]));
    for (k = 0; k < nt; k++) {
        face_descriptor f = sm.add_face(vd[(size_t)tri[3 * k]], vd[(size_t)tri[3 * k + 1]], vd[(size_t)tri[3 * k + 2]]);
        if (f == Mesh::null_face()) {
            std::fprintf(stderr, "cgal_arap_ref: %s: triangle %zu makes the mesh non-manifold\n", inp, k);
            return 1;
        }
    }
    for (k = 0; k < nv; k++)
        if (sm.is_isolated(vd[k])) {
            std::fprintf(stderr, "cgal_arap_ref: %s: vertex %zu is in no face\n", inp, k + 1);
            return 1;
        }
    halfedge_descriptor bhd = CGAL::Polygon_mesh_processing::longest_border(sm).first;
    if (bhd == Mesh::null_halfedge()) {
        std::fprintf(stderr, "cgal_arap_ref: %s: the mesh has no border (not a disk)\n", inp);
        return 1;
    }
    typedef Mesh::Property_map<vertex_descriptor, Point_2> UV_pmap;
    UV_pmap uv = sm.add_property_map<vertex_descriptor, Point_2>("v:uv").first;
    typedef SMP::ARAP_parameterizer_3<Mesh> Parameterizer;
    Parameterizer param(Parameterizer::Border_parameterizer(), Parameterizer::Solver_traits(), lambda,
                        (unsigned int)iters, tol);
    auto t0 = std::chrono::steady_clock::now();
    SMP::Error_code rc = SMP::parameterize(sm, param, bhd, uv);
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rc != SMP::OK) {
        std::fprintf(stderr, "cgal_arap_ref: %s: CGAL ARAP failed: %s\n", inp, SMP::get_error_message(rc));
        return 1;
    }
    FILE *f = std::fopen(outp, "w");
    if (!f) {
        std::fprintf(stderr, "cgal_arap_ref: %s: cannot create: %s\n", outp, std::strerror(errno));
        return 1;
    }
    std::fprintf(f, "# CGAL ARAP_parameterizer_3 (lambda %g, %ld iterations, tolerance %g) of %s\n", lambda, iters,
                 tol, inp);
    for (k = 0; k < nv; k++)
        std::fprintf(f, "v %.17g %.17g %.17g\n", xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]);
    for (k = 0; k < nv; k++)
        std::fprintf(f, "vt %.17g %.17g\n", uv[vd[k]].x(), uv[vd[k]].y());
    for (k = 0; k < nt; k++)
        std::fprintf(f, "f %ld/%ld %ld/%ld %ld/%ld\n", tri[3 * k] + 1, tri[3 * k] + 1, tri[3 * k + 1] + 1,
                     tri[3 * k + 1] + 1, tri[3 * k + 2] + 1, tri[3 * k + 2] + 1);
    if (std::fclose(f) != 0) {
        std::fprintf(stderr, "cgal_arap_ref: %s: write failed: %s\n", outp, std::strerror(errno));
        return 1;
    }
    std::printf("{\"seconds\": %.6f, \"vertices\": %zu, \"triangles\": %zu, \"lambda\": %g, \"iterations\": %ld}\n",
                secs, nv, nt, lambda, iters);
    return 0;
}
