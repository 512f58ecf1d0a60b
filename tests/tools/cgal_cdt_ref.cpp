// cgal_cdt_ref.cpp - reference for bench_tin (tests/benches only, never a
// product dependency): CGAL's constrained Delaunay triangulation of the same
// points and parcel rings, with the faces tagged by ring parity (CGAL's
// "mark domains" flood fill), timed and with its peak memory.
//
// Input (binary, native endianness): uint64 npts, npts x (double x, y),
// uint64 nrings, (nrings + 1) x uint64 ring offsets, then offs[nrings] x
// (double x, y).  Output, one line:
//   cgal_cdt_ref: vertices V faces F seconds S peak_kb K
// S = CPU seconds of the triangulation (points, constraints, tags), K = the
// process's peak RSS (ru_maxrss, its input arrays included).
// Kernel: Exact_predicates_inexact_constructions_kernel with
// Exact_intersections_tag (crossing constraints allowed).
// GPL-2.0-or-later.
#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>

#include <sys/resource.h>

#include <cstdint>
#include <cstdio>
#include <ctime>
#include <list>
#include <vector>

typedef CGAL::Exact_predicates_inexact_constructions_kernel K;
typedef CGAL::Triangulation_vertex_base_2<K> Vb;
typedef CGAL::Constrained_triangulation_face_base_2<K> Fbc;
typedef CGAL::Triangulation_face_base_with_info_2<int, K, Fbc> Fb;
typedef CGAL::Triangulation_data_structure_2<Vb, Fb> Tds;
typedef CGAL::Exact_intersections_tag Itag;
typedef CGAL::Constrained_Delaunay_triangulation_2<K, Tds, Itag> CDT;

static double cpu()
{
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        std::fprintf(stderr, "usage: cgal_cdt_ref INPUT.bin\n");
        return 2;
    }
    std::FILE *f = std::fopen(argv[1], "rb");
    if (!f) {
        std::perror(argv[1]);
        return 1;
    }
    uint64_t np = 0, nr = 0;
    bool ok = std::fread(&np, 8, 1, f) == 1;
    std::vector<K::Point_2> pts;
    for (uint64_t i = 0; ok && i < np; i++) {
        double xy[2];
        ok = std::fread(xy, 8, 2, f) == 2;
        pts.emplace_back(xy[0], xy[1]);
    }
    ok = ok && std::fread(&nr, 8, 1, f) == 1;
    std::vector<uint64_t> off(nr + 1);
    ok = ok && std::fread(off.data(), 8, nr + 1, f) == nr + 1;
    std::vector<K::Point_2> rv;
    for (uint64_t i = 0; ok && i < off[nr]; i++) {
        double xy[2];
        ok = std::fread(xy, 8, 2, f) == 2;
        rv.emplace_back(xy[0], xy[1]);
    }
    std::fclose(f);
    if (!ok) {
        std::fprintf(stderr, "cgal_cdt_ref: short input %s\n", argv[1]);
        return 1;
    }
    double t0 = cpu();
    CDT cdt;
    cdt.insert(pts.begin(), pts.end()); // spatially sorted insertion
    for (uint64_t r = 0; r < nr; r++) {
        uint64_t o = off[r], n = off[r + 1] - o;
        std::vector<CDT::Vertex_handle> vh(n);
        for (uint64_t k = 0; k < n; k++)
            vh[k] = cdt.insert(rv[o + k], vh[k ? k - 1 : 0] != CDT::Vertex_handle() ? vh[k - 1]->face() : CDT::Face_handle());
        for (uint64_t k = 0; k < n; k++)
            if (vh[k] != vh[(k + 1) % n])
                cdt.insert_constraint(vh[k], vh[(k + 1) % n]);
    }
    // tags: nesting level by flood fill across constrained edges (parity)
    for (CDT::All_faces_iterator it = cdt.all_faces_begin(); it != cdt.all_faces_end(); ++it)
        it->info() = -1;
    std::list<CDT::Edge> border;
    std::list<std::pair<CDT::Face_handle, int>> todo;
    todo.emplace_back(cdt.infinite_face(), 0);
    while (!todo.empty()) {
        CDT::Face_handle start = todo.front().first;
        int level = todo.front().second;
        todo.pop_front();
        if (start->info() != -1)
            continue;
        std::list<CDT::Face_handle> q;
        q.push_back(start);
        while (!q.empty()) {
            CDT::Face_handle fh = q.front();
            q.pop_front();
            if (fh->info() != -1)
                continue;
            fh->info() = level;
            for (int i = 0; i < 3; i++) {
                CDT::Face_handle n = fh->neighbor(i);
                if (n->info() != -1)
                    continue;
                if (cdt.is_constrained(CDT::Edge(fh, i)))
                    todo.emplace_back(n, level + 1);
                else
                    q.push_back(n);
            }
        }
    }
    double secs = cpu() - t0;
    size_t nf = 0, nin = 0;
    for (CDT::Finite_faces_iterator it = cdt.finite_faces_begin(); it != cdt.finite_faces_end(); ++it) {
        nf++;
        nin += (it->info() & 1) ? 1 : 0;
    }
    rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    std::printf("cgal_cdt_ref: vertices %zu faces %zu in_parcels %zu seconds %.3f peak_kb %ld\n",
                (size_t)cdt.number_of_vertices(), nf, nin, secs, (long)ru.ru_maxrss);
    return 0;
}
