/* cmd.h - the command verbs.  Each takes the arguments after the verb
 * (argv[0] is the verb itself) and returns the process exit status (an
 * rp_status value).  Only this layer prints. */
#ifndef REPOSE_CMD_H
#define REPOSE_CMD_H

int rp_cmd_run(int argc, char **argv);
int rp_cmd_validate(int argc, char **argv);
int rp_cmd_fill(int argc, char **argv);
int rp_cmd_compare(int argc, char **argv);

#define REPOSE_VERSION "0.1.0"

/* The commit the binary was built from (`git describe --always --dirty`
 * at build time, the Makefile's REPOSE_COMMIT), or "unknown" when the
 * source was not a git checkout (version.c). */
const char *rp_build_commit(void);

#endif
