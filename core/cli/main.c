/* main.c - `terrascene COMMAND [options]`: the command-line front end.
 * GPL-2.0-or-later. */
#include "cli_opt.h"

#include <stdio.h>
#include <string.h>

int cmd_info(int argc, char **argv);
int cmd_select(int argc, char **argv);
int cmd_tin(int argc, char **argv);
int cmd_flatten(int argc, char **argv);
int cmd_geodesic(int argc, char **argv);
int cmd_render(int argc, char **argv);
int cmd_build(int argc, char **argv);
int cmd_compare(int argc, char **argv);
int cmd_export(int argc, char **argv);

static const struct {
    const char *name;
    int (*fn)(int, char **);
    const char *summary;
} commands[] = {
    {"info", cmd_info, "summarise the inputs (--json)"},
    {"select", cmd_select, "pick each parcel's texture; --write stores it in the layer"},
    {"tin", cmd_tin, "build the constrained TIN and write it (.gpkg or .obj)"},
    {"flatten", cmd_flatten, "texture coordinates by flattening or projection (.obj)"},
    {"geodesic", cmd_geodesic, "fast-marching distances on an OBJ mesh from one vertex"},
    {"build", cmd_build, "build once and write a scene file (.gpkg) for render --scene"},
    {"render", cmd_render, "ray-cast the textured scene to an image"},
    {"compare", cmd_compare, "flattening vs. projection: renders, heat maps, metrics"},
    {"export", cmd_export, "the textured scene as glTF/GLB, textured OBJ or a web page"},
};

static void usage(FILE *f)
{
    size_t i;
    fprintf(f, "usage: terrascene COMMAND [options]   (terrascene COMMAND --help)\n\n"
               "terrascene %s: textured 3D views of agricultural land from GIS data.\n\n"
               "commands:\n",
            trs_version());
    for (i = 0; i < sizeof commands / sizeof commands[0]; i++)
        fprintf(f, "  %-10s %s\n", commands[i].name, commands[i].summary);
}

int main(int argc, char **argv)
{
    size_t i;
    if (argc < 2) {
        usage(stderr);
        return 2;
    }
    if (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h") || !strcmp(argv[1], "help")) {
        usage(stdout);
        return 0;
    }
    if (!strcmp(argv[1], "--version")) {
        printf("terrascene %s\n", trs_version());
        return 0;
    }
    for (i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (!strcmp(argv[1], commands[i].name))
            return commands[i].fn(argc - 1, argv + 1);
    {
        const char *near = cli_nearest(argv[1], &commands[0].name, sizeof commands / sizeof commands[0],
                                       sizeof commands[0]);
        if (near)
            fprintf(stderr, "terrascene: unknown command '%s' (did you mean %s? terrascene --help lists them)\n",
                    argv[1], near);
        else
            fprintf(stderr, "terrascene: unknown command '%s' (terrascene --help lists them)\n", argv[1]);
    }
    return 2;
}
