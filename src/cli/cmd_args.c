/* cmd_args.c - the verbs' option parser; see cmd_args.h. */
#include "cmd_args.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "repose/core/status.h"

int rp_arg_double(const char *s, double *v)
{
    char *end;
    errno = 0;
    double x = strtod(s, &end);
    if (end == s || *end || errno || !isfinite(x))
        return -1;
    *v = x;
    return 0;
}

int rp_arg_long(const char *s, long long *v)
{
    char *end;
    errno = 0;
    long long x = strtoll(s, &end, 10);
    if (end == s || *end || errno)
        return -1;
    *v = x;
    return 0;
}

/* One option's value into its destination; 0, or -1 when it is not what
 * the option wants. */
static int take_value(const rp_opt *o, const char *v)
{
    double x;
    switch (o->kind) {
    case RP_OPT_FLAG:
        *(int *)o->dest = 1;
        return 0;
    case RP_OPT_DOUBLE:
        if (rp_arg_double(v, &x) || x < o->min || x > o->max)
            return -1;
        *(double *)o->dest = x;
        return 0;
    case RP_OPT_INT:
    case RP_OPT_COUNT:
        /* a count may be written 1e6; it must still be a whole number */
        if (rp_arg_double(v, &x) || x != floor(x) || x < o->min || x > o->max)
            return -1;
        if (o->kind == RP_OPT_INT)
            *(int *)o->dest = (int)x;
        else
            *(size_t *)o->dest = (size_t)x;
        return 0;
    case RP_OPT_STRING:
        *(const char **)o->dest = v;
        return 0;
    case RP_OPT_CHOICE:
        for (int k = 0; o->choices[k]; k++)
            if (!strcmp(o->choices[k], v)) {
                *(int *)o->dest = k;
                return 0;
            }
        return -1;
    case RP_OPT_LIST:
        ((const char **)o->dest)[(*o->n)++] = v;
        return 0;
    case RP_OPT_CUSTOM:
        return o->parse(v, o->dest);
    }
    return -1;
}

static void choices_text(const rp_opt *o, char *buf, size_t size)
{
    size_t used = 0;
    buf[0] = 0;
    for (int k = 0; o->choices[k] && used < size; k++) {
        int w = snprintf(buf + used, size - used, "%s%s", k ? (o->choices[k + 1] ? ", " : " or ")
                                                            : "", o->choices[k]);
        if (w < 0)
            break;
        used += (size_t)w;
    }
}

int rp_args_parse(const char *verb, int argc, char **argv, const rp_opt *opts, size_t n_opts,
                  const char **operands, int min_operands, int max_operands, int *n_operands,
                  const char *operand_names, void (*usage)(FILE *f))
{
    struct option *lo = calloc(n_opts + 2, sizeof *lo);
    if (!lo) {
        fprintf(stderr, "repose %s: out of memory\n", verb);
        return RP_ERR_INTERNAL;
    }
    for (size_t k = 0; k < n_opts; k++)
        lo[k] = (struct option){opts[k].name,
                                opts[k].kind == RP_OPT_FLAG ? no_argument : required_argument, NULL,
                                (int)(256 + k)};
    lo[n_opts] = (struct option){"help", no_argument, NULL, 'h'};
    int rc = 0;
    *n_operands = 0;
    optind = 0; /* GNU: reinitialize, so that a second parse starts afresh */
    opterr = 0; /* our own messages */
    for (;;) {
        int c = getopt_long(argc, argv, "-:h", lo, NULL);
        if (c == -1)
            break;
        if (c == 'h') {
            usage(stdout);
            rc = -1;
            break;
        }
        if (c == 1) { /* an operand, in order ("-" at the start of the optstring) */
            if (*n_operands >= max_operands) {
                fprintf(stderr, "repose %s: unexpected argument <%s>: expected %s\n", verb, optarg,
                        operand_names);
                rc = RP_ERR_USAGE;
                break;
            }
            operands[(*n_operands)++] = optarg;
            continue;
        }
        if (c == ':') {
            fprintf(stderr, "repose %s: option <%s> needs a value\n", verb, argv[optind - 1]);
            rc = RP_ERR_USAGE;
            break;
        }
        if (c == '?' || c < 256 || c >= 256 + (int)n_opts) {
            fprintf(stderr, "repose %s: unknown option <%s>; try `repose %s --help`\n", verb,
                    argv[optind - 1], verb);
            rc = RP_ERR_USAGE;
            break;
        }
        const rp_opt *o = &opts[c - 256];
        if (take_value(o, optarg) != 0) {
            char expect[512];
            if (o->kind == RP_OPT_CHOICE && !o->what)
                choices_text(o, expect, sizeof expect);
            else
                snprintf(expect, sizeof expect, "%s", o->what ? o->what : "another value");
            fprintf(stderr, "repose %s: --%s <%s>: expected %s\n", verb, o->name, optarg, expect);
            rc = RP_ERR_USAGE;
            break;
        }
        if (o->given)
            *o->given = 1;
    }
    /* operands after `--` */
    for (int a = optind; rc == 0 && a < argc; a++) {
        if (*n_operands >= max_operands) {
            fprintf(stderr, "repose %s: unexpected argument <%s>: expected %s\n", verb, argv[a],
                    operand_names);
            rc = RP_ERR_USAGE;
            break;
        }
        operands[(*n_operands)++] = argv[a];
    }
    free(lo);
    if (rc == 0 && *n_operands < min_operands) {
        fprintf(stderr, "repose %s: expected %s; try `repose %s --help`\n", verb, operand_names,
                verb);
        rc = RP_ERR_USAGE;
    }
    if (rc == RP_ERR_USAGE)
        usage(stderr);
    return rc;
}
