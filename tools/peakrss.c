/* peakrss.c - run a command and report its peak resident memory, for the
 * benchmarks (bench/common.py).
 *
 *   peakrss REPORT_FILE COMMAND [ARG]...
 *
 * Forks, execs COMMAND in the child, waits for it with wait4(2) and writes
 * "exit_code peak_rss_kB" to REPORT_FILE; exits with the child's exit code
 * (128 + signal when it was killed).  SIGINT and SIGTERM are passed on to
 * the child.  Why a launcher: Linux carries a process's largest resident
 * set across exec(2), so a command started straight from the Python bench
 * script reports the interpreter's 70-80 MB as its own peak; a child forked
 * here starts from this small process instead.
 */
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

static volatile sig_atomic_t child_pid;

static void pass_on(int sig)
{
    if (child_pid > 0)
        kill((pid_t)child_pid, sig);
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: peakrss REPORT_FILE COMMAND [ARG]...\n");
        return 2;
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = pass_on;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    pid_t pid = fork();
    if (pid < 0) {
        perror("peakrss: fork");
        return 1;
    }
    if (pid == 0) {
        signal(SIGINT, SIG_DFL);
        signal(SIGTERM, SIG_DFL);
        execvp(argv[2], argv + 2);
        perror("peakrss: exec");
        _exit(127);
    }
    child_pid = pid;
    int status = 0;
    struct rusage ru;
    pid_t w;
    do
        w = wait4(pid, &status, 0, &ru);
    while (w < 0 && errno == EINTR);
    int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    FILE *f = fopen(argv[1], "w");
    if (f) {
        fprintf(f, "%d %ld\n", code, ru.ru_maxrss);
        fclose(f);
    }
    return code;
}
