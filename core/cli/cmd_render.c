/* cmd_render.c - `terrascene render`.  GPL-2.0-or-later.
 * PLACEHOLDER: not implemented yet (the owning issue replaces this file). */
#include "cli.h"

int cmd_render(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    fprintf(stderr, "terrascene render: not implemented yet\n");
    return 2;
}
