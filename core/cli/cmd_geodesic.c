/* cmd_geodesic.c - `terrascene geodesic`.  GPL-2.0-or-later.
 * PLACEHOLDER: not implemented yet (the owning issue replaces this file). */
#include "cli.h"

int cmd_geodesic(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "terrascene geodesic: not implemented yet\n");
    return 2;
}
