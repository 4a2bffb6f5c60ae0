/* Host latency witness: one SCHED_FIFO 99 thread pinned to each online CPU wakes every PERIOD_US
 * microseconds (absolute deadlines, memory locked). A wake-up later than THRESHOLD_US is reported with
 * the time of the thread's previous wake-up, as the span in which that CPU was not seen running a
 * top-priority thread although one was due:
 *
 *     S <cpu> <t_previous_wake> <t_woke>      (CLOCK_REALTIME seconds, the clock of ROS header stamps)
 *
 * (From the previous wake-up, not from the missed deadline: while the thread sleeps nothing is
 * observed. When the host throttles the VM the thread is late at every wake-up and the spans join;
 * counted from the deadlines they would leave one period per wake-up between them unaccounted.)
 * When every CPU reports such a span at the same time, nothing on the machine could run: the
 * hypervisor had paused or throttled the virtual machine. The first line says what was obtained:
 *
 *     W <cpus> <period_us> <threshold_us> <scheduling>
 *
 * and every 100 ms a heartbeat "H <t>" tells the reader that the witness is alive up to t.
 * After a late wake-up the next deadline is one period after it (missed deadlines are not
 * replayed). Runs until SIGINT/SIGTERM or until its stdout is closed.
 * Each line goes out in one write(2) (shorter than PIPE_BUF, so atomic): no lock is shared between the
 * threads. A lock would invert priorities: the normal-priority heartbeat, holding it on a CPU that a
 * top-priority process then monopolises, would stall the other CPUs' witnesses behind it, and a busy CPU
 * would read as a machine stall.
 * Usage: host_latency_witness [period_us=250] [threshold_us=500]
 */
#define _GNU_SOURCE
#include <errno.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

static int64_t period_ns = 250000, threshold_ns = 500000;
static volatile sig_atomic_t stop = 0;

/* One line to stdout in one write(2); -1 once stdout is closed. */
static int emit(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static int emit(const char *fmt, ...) {
    char line[160];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    if (n < 0 || n >= (int)sizeof line) return -1;
    ssize_t w;
    while ((w = write(STDOUT_FILENO, line, (size_t)n)) < 0 && errno == EINTR) {}
    return w == n ? 0 : -1;
}

static int64_t now_ns(clockid_t c) {
    struct timespec t;
    clock_gettime(c, &t);
    return (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static void on_signal(int s) { (void)s; stop = 1; }

static void *watch(void *arg) {
    int cpu = (int)(intptr_t)arg;
    int64_t next = now_ns(CLOCK_MONOTONIC) + period_ns, previous = now_ns(CLOCK_REALTIME);
    while (!stop) {
        struct timespec d = {.tv_sec = next / 1000000000LL, .tv_nsec = next % 1000000000LL};
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &d, NULL) == EINTR && !stop) {}
        int64_t mono = now_ns(CLOCK_MONOTONIC), real = now_ns(CLOCK_REALTIME), late = mono - next;
        int64_t seen = previous;
        previous = real;
        if (late > threshold_ns) {
            if (emit("S %d %.6f %.6f\n", cpu, seen * 1e-9, real * 1e-9) != 0) stop = 1;
            next = mono + period_ns;
        } else {
            next += period_ns;
        }
    }
    return NULL;
}

int main(int argc, char **argv) {
    if (argc > 1) period_ns = atol(argv[1]) * 1000LL;
    if (argc > 2) threshold_ns = atol(argv[2]) * 1000LL;
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGPIPE, on_signal);
    int n = (int)sysconf(_SC_NPROCESSORS_ONLN);
    const char *sched = "SCHED_FIFO 99";
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) { /* not fatal: page faults only add noise */ }
    pthread_attr_t attr;
    pthread_attr_init(&attr);
    pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
    pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
    struct sched_param sp = {.sched_priority = 99};
    pthread_attr_setschedparam(&attr, &sp);
    pthread_t *threads = calloc(n, sizeof *threads);
    int fifo = 1;
    for (int c = 0; c < n; c++) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(c, &set);
        pthread_attr_setaffinity_np(&attr, sizeof set, &set);
        if (fifo && pthread_create(&threads[c], &attr, watch, (void *)(intptr_t)c) == 0) continue;
        /* real-time scheduling refused: the witness still runs, but its reports say little */
        fifo = 0;
        sched = "normal (SCHED_FIFO refused)";
        pthread_attr_setinheritsched(&attr, PTHREAD_INHERIT_SCHED);
        if (pthread_create(&threads[c], &attr, watch, (void *)(intptr_t)c) != 0) {
            perror("pthread_create");
            return 1;
        }
    }
    emit("W %d %lld %lld %s\n", n, (long long)(period_ns / 1000), (long long)(threshold_ns / 1000), sched);
    while (!stop) {
        struct timespec beat = {.tv_sec = 0, .tv_nsec = 100000000};
        nanosleep(&beat, NULL);
        if (emit("H %.6f\n", now_ns(CLOCK_REALTIME) * 1e-9) != 0) stop = 1;
    }
    for (int c = 0; c < n; c++) pthread_join(threads[c], NULL);
    return 0;
}
