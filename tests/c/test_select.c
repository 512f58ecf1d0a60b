/* test_select.c - dominant vegetation selection rules. */
#include "select.h"
#include "tcheck.h"

#include <math.h>

TEST(select_largest_area_wins)
{
    /* fields corn, wheat, barley, unused -> texture rows 0..3 */
    const double a[] = {10, 30, 20, 0, /* wheat */
                        5, 0, 0, 90,   /* unused field dominates */
                        0, 0, 7, NAN}; /* barley, NULL ignored */
    const int32_t rows[] = {0, 1, 2, 3};
    int32_t r[3], v[3];
    size_t fb = select_dominant(3, 4, a, rows, 3, r, v);
    CHECK_EQ_INT(fb, 0);
    CHECK_EQ_INT(r[0], 1);
    CHECK_EQ_INT(v[0], 1);
    CHECK_EQ_INT(r[1], 3);
    CHECK_EQ_INT(v[1], 3);
    CHECK_EQ_INT(r[2], 2);
    CHECK_EQ_INT(v[2], 2);
}

TEST(select_tie_goes_to_earlier_texture_row)
{
    /* fields in order (wheat, corn) but the table lists corn first */
    const double a[] = {50, 50};
    const int32_t rows[] = {1, 0};
    int32_t r, v;
    select_dominant(1, 2, a, rows, 3, &r, &v);
    CHECK_EQ_INT(r, 0);
    CHECK_EQ_INT(v, 1);
}

TEST(select_all_zero_or_null_gives_unused)
{
    const double a[] = {0, 0, NAN, 0, NAN, NAN, NAN, NAN};
    const int32_t rows[] = {0, 1, 2, 3};
    int32_t r[2], v[2];
    size_t fb = select_dominant(2, 4, a, rows, 3, r, v);
    CHECK_EQ_INT(fb, 2);
    CHECK_EQ_INT(r[0], 3);
    CHECK_EQ_INT(v[0], -1);
    CHECK_EQ_INT(r[1], 3);
}

TEST(select_find_row_exact_then_case_insensitive)
{
    char *veg[] = {"Corn", "corn", "Wheat"};
    CHECK_EQ_INT(select_find_row(3, veg, "corn"), 1);
    CHECK_EQ_INT(select_find_row(3, veg, "WHEAT"), 2);
    CHECK_EQ_INT(select_find_row(3, veg, "rye"), -1);
}

int main(void)
{
    RUN(select_largest_area_wins);
    RUN(select_tie_goes_to_earlier_texture_row);
    RUN(select_all_zero_or_null_gives_unused);
    RUN(select_find_row_exact_then_case_insensitive);
    return tcheck_summary("select");
}
