// Pass 1 of the fast kernel (src/particles/fast_pairs/pack.rs, `pack_avx512`) four ways, on
// 24-candidate chunks of random indices into N points: AVX-512 gathers, plain loads into
// _mm256_set_pd, scalar code, and one masked load per candidate with a 4 x 4 transpose.
// Prints ns per candidate. Not part of the build:
//   gcc -O2 benches/probes/gather_probe.c -o /tmp/gather_probe && /tmp/gather_probe 200
// (the argument: how many distinct points the candidates index, 200 ~ L1, 4000 ~ L2).
// docs/performance_history.md ("Another host") has what it measured on the build machine.
#include <immintrin.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#define N 4096
#define M 64
#define SIMD __attribute__((target("avx2,avx512f,avx512vl")))
static double pos[N * 3];
static unsigned idx[1 << 20];
static float out[4][M + 8];
static double now(void) { struct timespec a; clock_gettime(CLOCK_MONOTONIC, &a); return a.tv_sec + a.tv_nsec * 1e-9; }

/* What every SIMD variant does once it has 4 candidates' x, y, z: offsets, r^2, and those
   within R (r^2 < 2.25) compressed to the front, as pack_avx512 does. */
SIMD static inline __attribute__((always_inline)) int pack4(__m256d x, __m256d y, __m256d z,
    __m256d px, __m256d py, __m256d pz, int n) {
  __m256d dx = _mm256_sub_pd(x, px), dy = _mm256_sub_pd(y, py), dz = _mm256_sub_pd(z, pz);
  __m256d r2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)), _mm256_mul_pd(dz, dz));
  __mmask8 in = _mm256_cmp_pd_mask(r2, _mm256_set1_pd(2.25), _CMP_LT_OQ);
  _mm_storeu_ps(out[0] + n, _mm_maskz_compress_ps(in, _mm256_cvtpd_ps(dx)));
  _mm_storeu_ps(out[1] + n, _mm_maskz_compress_ps(in, _mm256_cvtpd_ps(dy)));
  _mm_storeu_ps(out[2] + n, _mm_maskz_compress_ps(in, _mm256_cvtpd_ps(dz)));
  _mm_storeu_ps(out[3] + n, _mm_maskz_compress_ps(in, _mm256_cvtpd_ps(r2)));
  return n + __builtin_popcount(in);
}

SIMD int pass_gather(const unsigned *ch, int len, __m256d x, __m256d y, __m256d z) {
  int n = 0;
  for (int s = 0; s < len; s += 4) {
    __m128i j = _mm_loadu_si128((const __m128i *)(ch + s));
    __m128i j3 = _mm_add_epi32(j, _mm_add_epi32(j, j));
    n = pack4(x, y, z, _mm256_i32gather_pd(pos, j3, 8), _mm256_i32gather_pd(pos + 1, j3, 8),
              _mm256_i32gather_pd(pos + 2, j3, 8), n);
  }
  return n;
}

SIMD int pass_loads(const unsigned *ch, int len, __m256d x, __m256d y, __m256d z) {
  int n = 0;
  for (int s = 0; s < len; s += 4) {
    const double *a = pos + 3 * ch[s], *b = pos + 3 * ch[s + 1], *c = pos + 3 * ch[s + 2], *d = pos + 3 * ch[s + 3];
    n = pack4(x, y, z, _mm256_set_pd(d[0], c[0], b[0], a[0]), _mm256_set_pd(d[1], c[1], b[1], a[1]),
              _mm256_set_pd(d[2], c[2], b[2], a[2]), n);
  }
  return n;
}

SIMD int pass_transpose(const unsigned *ch, int len, __m256d x, __m256d y, __m256d z) {
  int n = 0;
  for (int s = 0; s < len; s += 4) {
    __m256d a = _mm256_maskz_loadu_pd(7, pos + 3 * ch[s]), b = _mm256_maskz_loadu_pd(7, pos + 3 * ch[s + 1]);
    __m256d c = _mm256_maskz_loadu_pd(7, pos + 3 * ch[s + 2]), d = _mm256_maskz_loadu_pd(7, pos + 3 * ch[s + 3]);
    __m256d t0 = _mm256_unpacklo_pd(a, b), t1 = _mm256_unpackhi_pd(a, b);
    __m256d t2 = _mm256_unpacklo_pd(c, d), t3 = _mm256_unpackhi_pd(c, d);
    n = pack4(x, y, z, _mm256_permute2f128_pd(t0, t2, 0x20), _mm256_permute2f128_pd(t1, t3, 0x20),
              _mm256_permute2f128_pd(t0, t2, 0x31), n);
  }
  return n;
}

int pass_scalar(const unsigned *ch, int len, double xi, double yi, double zi) {
  int n = 0;
  for (int s = 0; s < len; s++) {
    const double *a = pos + 3 * ch[s];
    double dx = xi - a[0], dy = yi - a[1], dz = zi - a[2], r2 = dx * dx + dy * dy + dz * dz;
    out[0][n] = dx; out[1][n] = dy; out[2][n] = dz; out[3][n] = r2;
    n += r2 < 2.25;
  }
  return n;
}

SIMD static int run(int v, const unsigned *ch, double xi, double yi, double zi) {
  __m256d x = _mm256_set1_pd(xi), y = _mm256_set1_pd(yi), z = _mm256_set1_pd(zi);
  switch (v) {
    case 0: return pass_gather(ch, 24, x, y, z);
    case 1: return pass_loads(ch, 24, x, y, z);
    case 2: return pass_transpose(ch, 24, x, y, z);
    default: return pass_scalar(ch, 24, xi, yi, zi);
  }
}

int main(int argc, char **argv) {
  int ws = argc > 1 ? atoi(argv[1]) : 0;
  if (ws < 1 || ws > N) { fprintf(stderr, "usage: %s POINTS (1..%d)\n", argv[0], N); return 2; }
  const char *names[] = {"gather", "loads", "transpose", "scalar"};
  srand(1);
  for (int i = 0; i < N * 3; i++) pos[i] = (rand() % 1000) / 400.0;
  for (int i = 0; i < (1 << 20); i++) idx[i] = rand() % ws;
  for (int v = 0; v < 4; v++) {
    long tot = 0;
    double t0 = now();
    for (int rep = 0; rep < 20; rep++)
      for (int c = 0; c + 24 <= (1 << 20); c += 24) tot += run(v, idx + c, pos[3 * (c % ws)], 1.2, 1.1);
    double t = now() - t0;
    printf("%s: %.2f ns/candidate (%ld packed)\n", names[v], t / (20.0 * (1 << 20)) * 1e9, tot);
  }
  return 0;
}
