/* cmd_flatten.c - `terrascene flatten`.  GPL-2.0-or-later.
 * PLACEHOLDER: not implemented yet (the owning issue replaces this file). */
#include "cli.h"

int cmd_flatten(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "terrascene flatten: not implemented yet\n");
    return 2;
}
