/* test_objload.c - the CLI's OBJ reader (core/cli/objload.c): index
 * arithmetic at the limits of long, repeated faces, allocation failures.
 * (Its forms and messages are tested in test_fmm.c.) */
#include "tcheck.h"
#include "trs_internal.h"

#include "../../core/cli/objload.c"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const PATH = "build/tests/objload_bounds.obj";

static int load_text(const char *text, obj_mesh *om, char *err, size_t errlen)
{
    FILE *f = fopen(PATH, "w");
    if (!f)
        return -100;
    fputs(text, f);
    fclose(f);
    return obj_load(PATH, om, err, errlen);
}

TEST(objload_index_at_long_min_is_out_of_range)
{
    obj_mesh om;
    char err[256];
    /* LONG_MIN: negating it was undefined behaviour (UBSan) */
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9223372036854775808\n", &om, err, sizeof err),
                 TRS_ERR_INPUT);
    CHECK_MSG(strstr(err, "objload_bounds.obj:4:") && strstr(err, "out of range"), "%s", err);
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -9223372036854775807\n", &om, err, sizeof err),
                 TRS_ERR_INPUT);
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/-9223372036854775808 2 3\nvt 0 0\n", &om, err,
                           sizeof err),
                 TRS_ERR_INPUT);
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9223372036854775807\n", &om, err, sizeof err),
                 TRS_ERR_INPUT);
    /* beyond long: a clear refusal, not a wrap */
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -99999999999999999999\n", &om, err, sizeof err),
                 TRS_ERR_INPUT);
    /* the largest valid negative index still works */
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n", &om, err, sizeof err), 0);
    CHECK_EQ_INT(om.nt, 1);
    if (om.nt == 1)
        CHECK(om.tri[0] == 0 && om.tri[1] == 1 && om.tri[2] == 2);
    obj_mesh_free(&om);
}

TEST(objload_repeated_faces_are_kept_once_in_file_order)
{
    obj_mesh om;
    char err[256];
    size_t len = 0, cap = 1 << 20, i, nrep = 20000;
    char *t = malloc(cap);
    len += (size_t)snprintf(t + len, cap - len, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng a\nf 1 2 3\n");
    for (i = 0; i < nrep; i++) /* the same triangle, every rotation and both windings */
        len += (size_t)snprintf(t + len, cap - len, "%s\n",
                                (const char *const[]){"f 1 2 3", "f 2 3 1", "f 3 2 1", "f 1 3 2"}[i % 4]);
    len += (size_t)snprintf(t + len, cap - len, "g b\nf 1 3 4\nf 4 3 1\nf 1 2 3 4\n");
    CHECK_EQ_INT(load_text(t, &om, err, sizeof err), 0);
    /* kept: {1,2,3} in a, {1,3,4} in b, and the quad's {1,2,3} (group b:
     * the same corners in another group are another face) */
    CHECK_EQ_INT(om.nt, 3);
    CHECK_EQ_INT(om.ndup, nrep + 2);
    CHECK_EQ_INT(om.nfaces, nrep + 4);
    if (om.nt == 3) {
        CHECK(om.tri[0] == 0 && om.tri[1] == 1 && om.tri[2] == 2);
        CHECK(om.tri[3] == 0 && om.tri[4] == 2 && om.tri[5] == 3);
        CHECK(om.tri[6] == 0 && om.tri[7] == 1 && om.tri[8] == 2);
        CHECK(om.tri_group[0] == 0 && om.tri_group[1] == 1 && om.tri_group[2] == 1);
        /* the kept triangles' numbers in the file (1 + nrep triangles in a,
         * then b's: {1,3,4}, {4,3,1} dropped, the quad's two) */
        CHECK(om.tri_src && om.tri_src[0] == 0 && om.tri_src[1] == (int32_t)nrep + 1 &&
              om.tri_src[2] == (int32_t)nrep + 3);
    }
    /* the same vertices with other texture coordinates: another face */
    obj_mesh_free(&om);
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\n"
                           "f 1/1 2/2 3/3\nf 2/2 3/3 1/1\nf 1/2 2/1 3/3\n",
                           &om, err, sizeof err),
                 0);
    CHECK_EQ_INT(om.nt, 2);
    CHECK_EQ_INT(om.ndup, 1);
    obj_mesh_free(&om);
    /* a mesh with no repeats keeps everything */
    CHECK_EQ_INT(load_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2 4\n", &om, err, sizeof err), 0);
    CHECK_EQ_INT(om.nt, 3);
    CHECK_EQ_INT(om.ndup, 0);
    CHECK(om.tri_src == NULL);
    obj_mesh_free(&om);
    free(t);
}

TEST(objload_dedup_allocation_failure_is_reported)
{
    obj_mesh om;
    char err[256];
    long n, i;
    const char *text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 3 2 1\n";
    trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(load_text(text, &om, err, sizeof err), 0);
    n = trs_debug_fail_alloc_after(-1);
    CHECK_EQ_INT(om.nt, 1);
    obj_mesh_free(&om);
    for (i = 0; i < n; i++) {
        int rc;
        trs_debug_fail_alloc_after(i);
        rc = obj_load(PATH, &om, err, sizeof err);
        trs_debug_fail_alloc_after(-1);
        CHECK_MSG(rc == TRS_ERR_NOMEM, "allocation %ld: rc %d", i, rc);
        CHECK(om.xyz == NULL && om.tri == NULL);
    }
}

int main(void)
{
    RUN(objload_index_at_long_min_is_out_of_range);
    RUN(objload_repeated_faces_are_kept_once_in_file_order);
    RUN(objload_dedup_allocation_failure_is_reported);
    remove(PATH);
    return tcheck_summary("objload");
}
