/*
 * Timing harness for the baseline right-hand sides (bench/baselines/run.py).
 *
 * Links against one generated translation unit that defines
 *     void bench_rhs(const double z[12], const double *p, double out[NOUT]);
 * (an N = 4 Cayley-form RHS, NOUT = 12, or its Jacobian, NOUT = its number of stored entries:
 * state z = [q, omega], parameters and inputs p), compiled separately so the compiler cannot
 * hoist the call out of the timing loop. NOUT is 12 unless given with -DNOUT=...
 *
 * Usage: harness INPUT_FILE
 *   INPUT_FILE holds z[0..12] followed by the parameters (at most 64 numbers in all).
 * Prints one JSON object: {"ns_per_eval": median over rounds, "min": fastest round,
 * "rounds": [...], "out": [...]}.
 *
 * Method: calibrate the batch size so that one batch takes about 2 ms, then time 101 batches
 * with clock_gettime(CLOCK_MONOTONIC) and report the median and the minimum ns per evaluation
 * (on a shared machine a batch that was preempted only gets slower, so the minimum is the
 * cost of the code itself). The input is re-read through a compiler barrier before every call
 * and the output consumed after it.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#ifndef NOUT
#define NOUT 12
#endif

void bench_rhs(const double z[12], const double *p, double out[NOUT]);

#define ROUNDS 101

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static double batch(const double *z, const double *p, double *out, long n) {
    double t0 = now_ns();
    for (long i = 0; i < n; i++) {
        __asm__ volatile("" : : "r"(z), "r"(p), "r"(out) : "memory");
        bench_rhs(z, p, out);
        __asm__ volatile("" : : "r"(out) : "memory");
    }
    return (now_ns() - t0) / (double)n;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s INPUT_FILE\n", argv[0]);
        return 2;
    }
    FILE *f = fopen(argv[1], "r");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    double in[64];
    int count = 0;
    while (count < 64 && fscanf(f, "%lf", &in[count]) == 1) count++;
    fclose(f);
    if (count < 12) {
        fprintf(stderr, "%s: expected z[12] and the parameters\n", argv[1]);
        return 2;
    }
    double *z = in, *p = in + 12, out[NOUT];

    /* Calibration: the fastest of 5 trials per size, so that a preempted trial cannot make the
       batches too small. */
    long n = 1;
    for (;;) {
        double per = batch(z, p, out, n);
        for (int k = 0; k < 4; k++) {
            double again = batch(z, p, out, n);
            if (again < per) per = again;
        }
        if (per * (double)n > 2e5 || n > (1L << 28)) {
            n = (long)(2e6 / (per > 0.1 ? per : 0.1));
            if (n < 1) n = 1;
            break;
        }
        n *= 4;
    }
    double t[ROUNDS], sorted[ROUNDS];
    for (int r = 0; r < ROUNDS; r++) t[r] = sorted[r] = batch(z, p, out, n);
    qsort(sorted, ROUNDS, sizeof(double), cmp);

    printf("{\"ns_per_eval\": %.4f, \"min\": %.4f, \"batch\": %ld, \"rounds\": [",
           sorted[ROUNDS / 2], sorted[0], n);
    for (int r = 0; r < ROUNDS; r++) printf("%s%.4f", r ? ", " : "", t[r]);
    printf("], \"out\": [");
    for (int i = 0; i < NOUT; i++) printf("%s%.17g", i ? ", " : "", out[i]);
    printf("]}\n");
    return 0;
}
