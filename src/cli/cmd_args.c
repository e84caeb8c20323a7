/* cmd_args.c - command-line option values; see cmd_args.h. */
#include "cmd_args.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>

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

const char *rp_arg_value(int argc, char **argv, int *a, const char *eq)
{
    if (eq)
        return eq + 1;
    if (*a + 1 < argc)
        return argv[++*a];
    return NULL;
}
