/* cmd_select.c - `terrascene select`.  GPL-2.0-or-later.
 * PLACEHOLDER: not implemented yet (the owning issue replaces this file). */
#include "cli.h"

int cmd_select(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "terrascene select: not implemented yet\n");
    return 2;
}
