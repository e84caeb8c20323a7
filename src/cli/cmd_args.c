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

/* A word that the shell reads as itself. */
static int shell_plain(const char *v)
{
    if (!v[0])
        return 0;
    for (const char *c = v; *c; c++)
        if (!strchr("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=:,+@%", *c))
            return 0;
    return 1;
}

char *rp_args_command_line(int argc, char *const *argv, const char *extra)
{
    size_t cap = 16 + (extra ? strlen(extra) + 1 : 0);
    for (int a = 0; a < argc; a++)
        cap += 4 * strlen(argv[a]) + 3;
    char *s = malloc(cap);
    if (!s)
        return NULL;
    size_t n = 0;
    for (int a = 0; a < argc; a++) {
        const char *v = argv[a];
        if (a)
            s[n++] = ' ';
        if (shell_plain(v)) {
            memcpy(s + n, v, strlen(v));
            n += strlen(v);
            continue;
        }
        s[n++] = '\'';
        for (const char *c = v; *c; c++) {
            if (*c == '\'') {
                memcpy(s + n, "'\\''", 4);
                n += 4;
            } else {
                s[n++] = *c;
            }
        }
        s[n++] = '\'';
    }
    s[n] = 0;
    if (extra && extra[0])
        snprintf(s + n, cap - n, "%s%s", n ? " " : "", extra);
    return s;
}

/* A number and what follows it, the unit: 0 when the number is finite
 * and >= 0 and the unit one of names[], whose factor goes to *f. */
static int number_unit(const char *s, const char *const *names, const double *factors,
                       size_t n_units, double *v)
{
    char *end;
    errno = 0;
    double x = strtod(s, &end);
    if (end == s || errno || !isfinite(x) || x < 0)
        return -1;
    while (*end == ' ')
        end++;
    for (size_t k = 0; k < n_units; k++)
        if (!strcmp(end, names[k])) {
            *v = x * factors[k];
            return isfinite(*v) ? 0 : -1;
        }
    return -1;
}

int rp_arg_bytes(const char *s, void *dest)
{
    static const char *const names[] = {"", "B", "k", "kB", "K", "M", "MB", "G", "GB", "T",
                                        "TB", "KiB", "MiB", "GiB", "TiB", "P", "PB"};
    static const double f[] = {1, 1, 1e3, 1e3, 1e3, 1e6, 1e6, 1e9, 1e9, 1e12, 1e12, 1024.0,
                               1048576.0, 1073741824.0, 1099511627776.0, 1e15, 1e15};
    double v;
    if (number_unit(s, names, f, sizeof f / sizeof *f, &v) != 0 || !(v >= 1))
        return -1;
    *(double *)dest = v;
    return 0;
}

int rp_arg_duration(const char *s, void *dest)
{
    static const char *const names[] = {"", "s", "min", "h", "d"};
    static const double f[] = {1, 1, 60, 3600, 86400};
    double v;
    if (number_unit(s, names, f, sizeof f / sizeof *f, &v) != 0 || !(v > 0))
        return -1;
    *(double *)dest = v;
    return 0;
}
