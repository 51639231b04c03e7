/* The floor of one hand-off between two processes on one CPU: a futex word in shared memory,
 * passed back and forth 200 000 times, each side sleeping in FUTEX_WAIT until the other wakes it
 * (the same wait and wake a role's iceoryx2 event does, without iceoryx2).
 *
 *   gcc -O2 -o handoff handoff.c && ./handoff      # both on CPU 0
 *   ./handoff 1                                    # the second process on CPU 1
 */
#define _GNU_SOURCE
#include <linux/futex.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static long futex(atomic_int *word, int op, int value) {
    return syscall(SYS_futex, word, op, value, NULL, NULL, 0);
}

static void pin(int cpu) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    sched_setaffinity(0, sizeof set, &set);
}

int main(int argc, char **argv) {
    const int n = 200000;
    int other_cpu = argc > 1 ? atoi(argv[1]) : 0;
    atomic_int *word = mmap(NULL, 4096, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0);
    struct timespec t0, t1;
    pin(0);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    if (fork() == 0) {
        pin(other_cpu);
        for (int i = 0; i < n; i++) {
            while (atomic_load(word) != 2 * i + 1) futex(word, FUTEX_WAIT, 2 * i);
            atomic_store(word, 2 * i + 2);
            futex(word, FUTEX_WAKE, 1);
        }
        _exit(0);
    }
    for (int i = 0; i < n; i++) {
        atomic_store(word, 2 * i + 1);
        futex(word, FUTEX_WAKE, 1);
        while (atomic_load(word) != 2 * i + 2) futex(word, FUTEX_WAIT, 2 * i + 1);
    }
    wait(NULL);
    clock_gettime(CLOCK_MONOTONIC, &t1);
    double us = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / 1e3 / n;
    printf("round trip %.2f us, one hand-off %.2f us\n", us, us / 2);
    return 0;
}
