/* cmd_tin.c - `terrascene tin`.  GPL-2.0-or-later.
 * PLACEHOLDER: not implemented yet (the owning issue replaces this file). */
#include "cli.h"

int cmd_tin(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "terrascene tin: not implemented yet\n");
    return 2;
}
