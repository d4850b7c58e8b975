/* Floating-point FMA peak of one core: throughput over independent vector chains,
 * latency of one dependent chain, and the clock from a dependent imul chain (3 cycles
 * per imul on Intel and AMD cores since 2011). Widest vectors the compiler targets
 * (-march=native): 512-bit with AVX-512, else 256-bit. Thread CPU time, so that other
 * processes on a shared machine do not count. Built and run by benchmarks/roofline.py;
 * prints one "key value" pair a line. */
#include <stdio.h>
#include <time.h>

/* Chains: enough to cover the FMA latency (4 cycles) on two FMA units (8), and few
 * enough that they, b and c stay in registers: 16 of the 32 zmm registers of AVX-512,
 * 12 of the 16 ymm of AVX2 (with 16 chains there, gcc kept 5 accumulators on the stack
 * and the store-to-load round trips cut a Zen 3 core's measured peak from 7.4 to 4.6
 * FMAs a cycle). */
#if defined(__AVX512F__)
#define VBYTES 64
#define CHAINS 16
#define RN(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) \
              X(8) X(9) X(10) X(11) X(12) X(13) X(14) X(15)
#else
#define VBYTES 32
#define CHAINS 12
#define RN(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11)
#endif
typedef double vd __attribute__((vector_size(VBYTES)));
typedef float vf __attribute__((vector_size(VBYTES)));

static double cpu_now(void) {
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

#define DECL(k) vec_t a##k = b * (1.0f + (k) * 1e-3f);
#define STEP(k) a##k = a##k * b + c;  /* contracted to one FMA (-ffp-contract=fast) */
#define SUM(k) s += a##k;

#define THROUGHPUT(NAME, T) \
static double NAME(long n) { \
    typedef T vec_t; \
    vec_t b = (vec_t){} + 0.999999f, c = (vec_t){} + 1e-7f, s = (vec_t){}; \
    RN(DECL) \
    double t = cpu_now(); \
    for (long i = 0; i < n; i++) { RN(STEP) __asm__ volatile("" : "+x"(a0)); } \
    t = cpu_now() - t; \
    RN(SUM) \
    if (s[0] == 12345.0f) puts(""); \
    return (double)CHAINS * n * (VBYTES / sizeof(s[0])) / t; \
}
#define LATENCY(NAME, T) \
static double NAME(long n) { \
    T b = (T){} + 0.999999f, c = (T){} + 1e-7f, a = b; \
    double t = cpu_now(); \
    for (long i = 0; i < n; i++) { a = a * b + c; __asm__ volatile("" : "+x"(a)); } \
    t = cpu_now() - t; \
    if (a[0] == 12345.0f) puts(""); \
    return t / n; \
}
THROUGHPUT(tp64, vd)
THROUGHPUT(tp32, vf)
LATENCY(lat64, vd)
LATENCY(lat32, vf)

static double clock_hz(long n) {
    long x = 3;
    double t = cpu_now();
    for (long i = 0; i < n; i++)
        __asm__ volatile("imul %0, %0\n\timul %0, %0\n\timul %0, %0\n\timul %0, %0" : "+r"(x));
    t = cpu_now() - t;
    return 12.0 * n / t;
}

int main(void) {
    long n = 50000000;
    double best[6] = {0, 0, 1e9, 1e9, 0, 0};
    for (int r = 0; r < 3; r++) {  /* best of 3 */
        double v;
        if ((v = clock_hz(n)) > best[4]) best[4] = v;
        if ((v = tp64(n / 2)) > best[0]) best[0] = v;
        if ((v = tp32(n / 2)) > best[1]) best[1] = v;
        if ((v = lat64(n)) < best[2]) best[2] = v;
        if ((v = lat32(n)) < best[3]) best[3] = v;
        if ((v = clock_hz(n)) > best[5]) best[5] = v;
    }
    printf("vector_bits %d\nchains %d\n", VBYTES * 8, CHAINS);
    printf("clock_ghz_start %.3f\nclock_ghz_end %.3f\n", best[4] / 1e9, best[5] / 1e9);
    printf("fma64_per_s %.4e\nfma32_per_s %.4e\n", best[0], best[1]);
    printf("fma64_latency_ns %.4f\nfma32_latency_ns %.4f\n", best[2] * 1e9, best[3] * 1e9);
    return 0;
}
