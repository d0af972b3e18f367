/* Latency of one dependent load over a working set of a given size: a random cyclic
 * permutation of 64-byte lines, each holding the address of the next, walked 2e7 times.
 * Random, so no prefetcher helps, and dependent, so no two loads overlap: the time per
 * load is the latency of the level that holds the set. Built and run by bench_memory.py.
 *
 *   memory_latency SIZE_MB...   prints "SIZE_MB NS_PER_LOAD" per size
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double seconds(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
  const size_t line = 64, loads = 20000000;
  for (int a = 1; a < argc; a++) {
    const size_t n = (size_t)(atof(argv[a]) * 1048576.0) / line;
    if (n < 2) return 2;
    char *mem = aligned_alloc(line, n * line);
    size_t *order = malloc(n * sizeof *order);
    if (!mem || !order) return 1;
    for (size_t i = 0; i < n; i++) order[i] = i;
    uint64_t s = 88172645463325252ULL;  /* xorshift: the same permutation every run */
    for (size_t i = n - 1; i > 0; i--) {
      s ^= s << 13; s ^= s >> 7; s ^= s << 17;
      const size_t j = s % (i + 1), t = order[i];
      order[i] = order[j];
      order[j] = t;
    }
    for (size_t i = 0; i < n; i++) *(void **)(mem + line * order[i]) = mem + line * order[(i + 1) % n];
    void **p = (void **)(mem + line * order[0]);
    for (size_t i = 0; i < n; i++) p = (void **)*p;  /* one lap to load the set */
    const double t0 = seconds();
    for (size_t i = 0; i < loads; i++) p = (void **)*p;
    const double t1 = seconds();
    /* p printed so the walk cannot be optimised away. */
    printf("%g %.3f %d\n", atof(argv[a]), 1e9 * (t1 - t0) / loads, p != NULL);
    free(order);
    free(mem);
  }
  return 0;
}
