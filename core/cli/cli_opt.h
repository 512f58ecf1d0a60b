/* cli_opt.h - the declarative option table of the terrascene CLI.
 * GPL-2.0-or-later.
 *
 * Every command describes its options as one array of cli_opt rows (name,
 * alias, type, range, destination), closed by a row whose name is NULL, and
 * hands it to cli_opt_parse, which also knows the common input options
 * (cli_inputs).  One parser, one set of messages: every error names the
 * option and what it accepts ("--width '40000': expected an integer in
 * [1, 32768] (pixels, the largest image side)"), a missing value, a value
 * given to a flag, an unknown option with the nearest name ("did you mean
 * --width?").  Values are "--name VALUE" or "--name=VALUE"; the last use of
 * an option wins.  The rows are built where the destinations live (each
 * command's locals) and carry their --help entry (label and text), which
 * cli_opt_help prints: a row is all there is to add an option.  render and
 * build keep prose help that groups options (CLI_NOHELP rows);
 * tests/cli/test_cli_options.py checks for every command that every row is
 * in --help and every option --help names is a row. */
#ifndef TRS_CLI_OPT_H
#define TRS_CLI_OPT_H

#include "cli.h"

#include <math.h>

enum cli_opt_type {
    CLI_OPT_FLAG,  /* no value: *(int *)dst = ival */
    CLI_OPT_STR,   /* *(const char **)dst = the value (argv's storage) */
    CLI_OPT_INT,   /* *(int *)dst: an integer in [lo, hi]; ival > 1: a multiple
                      of ival; choices "1,4,9,16": one of those */
    CLI_OPT_SIZE,  /* *(size_t *)dst: an integer in [lo, hi] */
    CLI_OPT_NUM,   /* *(double *)dst: a finite number in lo..hi (CLI_OPT_LO_OPEN /
                      CLI_OPT_HI_OPEN: that bound excluded; +-HUGE_VAL: none) */
    CLI_OPT_VEC,   /* (double *)dst: ival finite numbers "x,y[,z]" */
    CLI_OPT_ENUM,  /* *(int *)dst = values[k] for the k-th of choices "a|b|c" */
    CLI_OPT_CUSTOM /* parse(cmd, row, value): 0, or -1 after a message */
};

#define CLI_OPT_LO_OPEN 1u
#define CLI_OPT_HI_OPEN 2u
#define CLI_OPT_NONEMPTY 4u /* STR: an empty value is an error */

typedef struct cli_opt cli_opt;
struct cli_opt {
    const char *name;    /* "--width"; NULL closes the table */
    const char *alias;   /* "-o", or NULL */
    int type;            /* enum cli_opt_type */
    void *dst, *dst2;    /* destination(s) */
    double lo, hi;       /* INT, SIZE, NUM range */
    unsigned flags;      /* CLI_OPT_* */
    const char *choices; /* ENUM names "a|b"; INT allowed values "1,4,9,16" */
    const int *values;   /* ENUM: the value of each name (NULL: 0, 1, 2, ...) */
    int ival;            /* FLAG: value stored; VEC: count; INT: multiple of */
    const char *note;    /* meaning of the value, in messages ("pixels") */
    int (*parse)(const char *cmd, const cli_opt *row, const char *value);
    const char *label;   /* --help: the left column ("-o, --output OUT.obj"; NULL: name) */
    const char *help;    /* --help: the right column, lines split by '\n'; NULL: the row
                            is not listed by cli_opt_help (documented in prose) */
    int given;           /* set by cli_opt_parse: argv index of the last use, 0 = not given */
};

/* Row constructors (designated initialisers; unnamed fields are zero).  The
 * last argument is the row's --help entry, CLI_HELP(label, text), or
 * CLI_NOHELP where the command's help is prose (render, build). */
#define CLI_HELP(l, t) .label = (l), .help = (t)
#define CLI_NOHELP .help = NULL
#define CLI_FLAG(n, a, d, v, h) {.name = (n), .alias = (a), .type = CLI_OPT_FLAG, .dst = (d), .ival = (v), h}
#define CLI_STR(n, a, d, nt, h)                                                                    \
    {.name = (n), .alias = (a), .type = CLI_OPT_STR, .dst = (d), .note = (nt), h}
#define CLI_INT(n, d, l, hi_, nt, h)                                                               \
    {.name = (n), .type = CLI_OPT_INT, .dst = (d), .lo = (l), .hi = (hi_), .note = (nt), h}
#define CLI_SIZE(n, d, l, hi_, nt, h)                                                              \
    {.name = (n), .type = CLI_OPT_SIZE, .dst = (d), .lo = (l), .hi = (hi_), .note = (nt), h}
#define CLI_NUM(n, d, l, hi_, fl, nt, h)                                                           \
    {.name = (n), .type = CLI_OPT_NUM, .dst = (d), .lo = (l), .hi = (hi_), .flags = (fl), .note = (nt), h}
#define CLI_VEC(n, d, k, nt, h) {.name = (n), .type = CLI_OPT_VEC, .dst = (d), .ival = (k), .note = (nt), h}
#define CLI_ENUM(n, d, ch, vals, h)                                                                \
    {.name = (n), .type = CLI_OPT_ENUM, .dst = (d), .choices = (ch), .values = (vals), h}
#define CLI_CUSTOM(n, d, d2, fn, nt, h)                                                            \
    {.name = (n), .type = CLI_OPT_CUSTOM, .dst = (d), .dst2 = (d2), .parse = (fn), .note = (nt), h}
#define CLI_END {.name = NULL}

/** Parse argv[1..argc-1] against @p opts and, when @p in is not NULL, the
 *  common input options into @p in.  "--help"/"-h" calls @p help with the
 *  command's rows (it prints to stdout) and returns 1.  0: parsed; 2: a
 *  usage error, printed as "terrascene CMD: ..." on stderr. */
int cli_opt_parse(const char *cmd, cli_opt *opts, cli_inputs *in, int argc, char **argv,
                  void (*help)(const cli_opt *opts));

/** Print the --help entries of @p opts (rows with a help text, in table
 *  order): "  LABEL" padded to column @p col (two spaces when longer), then
 *  the text, its further lines starting at column @p col. */
void cli_opt_help(FILE *f, const cli_opt *opts, int col);

/** The row named @p name of @p opts (NULL if none). */
const cli_opt *cli_opt_find(const cli_opt *opts, const char *name);

/** Print "terrascene CMD: OPT 'VALUE': expected <what the row accepts>" (for
 *  custom rows' checks and the commands' own cross-option checks). */
void cli_opt_bad(const char *cmd, const cli_opt *row, const char *value);

/** The name nearest to @p s (edit distance at most 2) among @p n names, the
 *  k-th at ((const char *const *)((const char *)names + k * stride)); NULL
 *  if none is that near (the "did you mean" of unknown options and
 *  commands). */
const char *cli_nearest(const char *s, const char *const *names, size_t n, size_t stride);

/** Custom parsers shared by several commands. */
int cli_opt_scale(const char *cmd, const cli_opt *row, const char *value); /* dst int*, dst2 double* */

#endif
