/* cmd_args.h - reading the values of command-line options, shared by the
 * verbs: a number is the whole argument or an error, never a prefix. */
#ifndef REPOSE_CMD_ARGS_H
#define REPOSE_CMD_ARGS_H

/* 0 and *v set when s is entirely a finite number; -1 otherwise. */
int rp_arg_double(const char *s, double *v);
/* 0 and *v set when s is entirely a decimal integer in range; -1 otherwise. */
int rp_arg_long(const char *s, long long *v);

/* The value of the option at argv[*a]: what follows its '=' (eq points
 * at the '=', or is NULL), else the next argument (advancing *a); NULL
 * when there is none. */
const char *rp_arg_value(int argc, char **argv, int *a, const char *eq);

#endif
