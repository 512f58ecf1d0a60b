/* cmd_compare.c - `terrascene compare`.  GPL-2.0-or-later.
 * PLACEHOLDER: not implemented yet (the owning issue replaces this file). */
#include "cli.h"

int cmd_compare(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "terrascene compare: not implemented yet\n");
    return 2;
}
