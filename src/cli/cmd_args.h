/* cmd_args.h - one option parser for every verb (getopt_long underneath).
 *
 * A verb describes its options in a table of rp_opt; rp_args_parse reads
 * argv with getopt_long, so every verb takes --name VALUE and
 * --name=VALUE alike, options anywhere among the operands, and `--` to
 * end them; each value is checked against its kind (a number is the whole
 * argument or an error, never a prefix) and range.  Messages are printed
 * by the parser, as "repose VERB: ...", since it is the command layer. */
#ifndef REPOSE_CMD_ARGS_H
#define REPOSE_CMD_ARGS_H

#include <stddef.h>
#include <stdio.h>

typedef enum {
    RP_OPT_FLAG,   /* no value: *(int *)dest = 1 */
    RP_OPT_DOUBLE, /* *(double *)dest, in [min, max] */
    RP_OPT_INT,    /* *(int *)dest, an integer in [min, max] */
    RP_OPT_COUNT,  /* *(size_t *)dest, an integer in [min, max] (1e6 is accepted) */
    RP_OPT_STRING, /* *(const char **)dest = the argument */
    RP_OPT_CHOICE, /* *(int *)dest = the index of the argument in choices[] */
    RP_OPT_LIST,   /* repeatable: appended to (const char **)dest, count in *n */
    RP_OPT_CUSTOM  /* parse(value, dest) returns 0, or -1 with the expectation in `what` */
} rp_opt_kind;

typedef struct {
    const char *name;    /* without the leading "--" */
    rp_opt_kind kind;
    void *dest;
    double min, max;     /* numbers */
    const char *const *choices; /* CHOICE: NULL-terminated */
    size_t *n;           /* LIST: the count (dest must have room for argc entries) */
    int (*parse)(const char *value, void *dest); /* CUSTOM */
    const char *what;    /* the expectation, for messages: "a number of cells >= 1" */
    int *given;          /* set to 1 when the option appears (may be NULL) */
} rp_opt;

/* Parse argv[1..argc) of verb `verb` ("fill") against opts[0..n_opts):
 * the operands go to operands[0..max_operands), their count to
 * *n_operands.  -h/--help prints usage(stdout) and returns -1; a bad
 * option, value or operand count prints why, then usage(stderr), and
 * returns 2 (RP_ERR_USAGE); else 0.  min_operands..max_operands operands
 * are required; operand_names names them in messages ("DEM OUT_DIR"). */
int rp_args_parse(const char *verb, int argc, char **argv, const rp_opt *opts, size_t n_opts,
                  const char **operands, int min_operands, int max_operands, int *n_operands,
                  const char *operand_names, void (*usage)(FILE *f));

/* argv[0..argc) as one shell command line (malloc'ed; NULL when out of
 * memory): words that need it in single quotes, with ' written '\''; then
 * `extra` (may be NULL) appended as it is. */
char *rp_args_command_line(int argc, char *const *argv, const char *extra);

/* A size in bytes: a number with an optional unit k, M, G, T (powers of
 * 1000) or KiB, MiB, GiB, TiB (powers of 1024), "B" optional.  For
 * RP_OPT_CUSTOM: dest is a double. */
int rp_arg_bytes(const char *s, void *dest);
/* A duration: seconds, or a number with s, min, h, d ("2s", "1.5h").
 * For RP_OPT_CUSTOM: dest is a double, > 0. */
int rp_arg_duration(const char *s, void *dest);

/* 0 and *v set when s is entirely a finite number; -1 otherwise. */
int rp_arg_double(const char *s, double *v);
/* 0 and *v set when s is entirely a decimal integer in range; -1 otherwise. */
int rp_arg_long(const char *s, long long *v);

#endif
