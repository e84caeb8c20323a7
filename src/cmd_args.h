/* cmd_args.h - reading the values of command-line options, shared by the
 * verbs: a number is the whole argument or an error, never a prefix. */
#ifndef REPOSE_CMD_ARGS_H
#define REPOSE_CMD_ARGS_H

/* 0 and *v set when s is entirely a finite number; -1 otherwise. */
int rp_arg_double(const char *s, double *v);
/* 0 and *v set when s is entirely a decimal integer in range; -1 otherwise. */
int rp_arg_long(const char *s, long long *v);

#endif
