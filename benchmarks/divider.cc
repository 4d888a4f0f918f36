// The divider's share of Adam's update, timed apart from the kernel (benchmarks/divider.py
// builds this file as paperrepro.learning.fused_adam builds mlp_epoch.cc, and calls it).
//
// The loop is the arithmetic of a catch-up of zero-input rows: k Adam steps of zero gradient
// on eight weights at a time, in registers, between one load and one store of w, m and v
// (four vectors side by side), as mlp_epoch.cc's update computes each step:
//   m' = fma(-m, 1 - beta_1, m),  v' = fma(-v, 1 - beta_2, v),
//   w' = w - (m' * alpha) / (sqrt(v') + epsilon).
// Its square root comes from vsqrtps (the divider, which also does the division), or, for
// `fma_of_4` of each four vectors, from sqrt_fma: the estimate of rsqrt, two corrections on
// the FMA pipes and an exact test of the residual, with vsqrtps where the test fails. The
// plain pass (`alone`) is the divider's work and nothing else: w -= m / (sqrt(v) + epsilon).
// All run in XLA's floating-point mode (flush-to-zero, denormals read as zero).
#include <chrono>
#include <cstdint>
#include <cstring>
#include <immintrin.h>
#include <xmmintrin.h>

namespace {

constexpr int kGroup = 4;  // vectors in registers at once

class XlaFloatMode {  // as mlp_epoch.cc's: FTZ and DAZ, round to nearest; the caller's back
 public:
  XlaFloatMode() : saved_(_mm_getcsr()) {
    _mm_setcsr((saved_ & ~(_MM_ROUND_MASK | _MM_FLUSH_ZERO_MASK | 0x0040u)) |
               _MM_ROUND_NEAREST | _MM_FLUSH_ZERO_ON | 0x0040u);
  }
  ~XlaFloatMode() { _mm_setcsr(saved_); }

 private:
  unsigned saved_;
};

// sqrt(v) correctly rounded on the FMA pipes where an exact test proves it, else vsqrtps
// (counted in *fallbacks). s from rsqrt's estimate and two corrections; r = v - s*s is
// then exact, and s is taken where -s * ulp(s) < r <= s * ulp(s) and s is not a power of
// two (checked against vsqrtps for every positive normal float: paperrepro_divider_check).
// Below v = 2^-102, s * ulp(s) is flushed to zero and every vector falls back.
inline __m256 sqrt_fma(__m256 v, int64_t* fallbacks) {
  const __m256 y0 = _mm256_rsqrt_ps(v);
  const __m256 h = _mm256_mul_ps(_mm256_set1_ps(0.5f), y0);
  __m256 s = _mm256_mul_ps(v, y0);
  __m256 r = _mm256_fnmadd_ps(s, s, v);
  s = _mm256_fmadd_ps(r, h, s);
  r = _mm256_fnmadd_ps(s, s, v);
  s = _mm256_fmadd_ps(r, h, s);
  r = _mm256_fnmadd_ps(s, s, v);
  const __m256i sb = _mm256_castps_si256(s);
  const __m256i e = _mm256_and_si256(sb, _mm256_set1_epi32(0x7f800000));
  const __m256i ub = _mm256_max_epi32(_mm256_sub_epi32(e, _mm256_set1_epi32(23 << 23)),
                                      _mm256_setzero_si256());
  const __m256 t = _mm256_mul_ps(s, _mm256_castsi256_ps(ub));  // s * ulp(s)
  const __m256 ok = _mm256_and_ps(
      _mm256_and_ps(_mm256_cmp_ps(r, t, _CMP_LE_OQ),
                    _mm256_cmp_ps(r, _mm256_sub_ps(_mm256_setzero_ps(), t), _CMP_GT_OQ)),
      _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_and_si256(sb, _mm256_set1_epi32(0x7fffff)),
                                             _mm256_setzero_si256())));
  if (__builtin_expect(_mm256_movemask_ps(ok) != 0xff, 0)) {
    ++*fallbacks;
    return _mm256_sqrt_ps(v);
  }
  return s;
}

template <int kFmaOf4>
void catch_up(float* w, float* m, float* v, int64_t n, int64_t k, const float* alphas,
              float c1, float c2, float eps, int64_t* fallbacks) {
  const __m256 c18 = _mm256_set1_ps(c1), c28 = _mm256_set1_ps(c2), eps8 = _mm256_set1_ps(eps);
  for (int64_t o = 0; o < n; o += 8 * kGroup) {
    __m256 w0[kGroup], m0[kGroup], v0[kGroup];
    for (int q = 0; q < kGroup; ++q) {
      w0[q] = _mm256_loadu_ps(w + o + 8 * q);
      m0[q] = _mm256_loadu_ps(m + o + 8 * q);
      v0[q] = _mm256_loadu_ps(v + o + 8 * q);
    }
    for (int64_t j = 0; j < k; ++j) {
      const __m256 a8 = _mm256_set1_ps(alphas[j]);
      for (int q = 0; q < kGroup; ++q) {
        // mlp_epoch.cc's moments8 with a zero input: fma(fma(0, d, -m), c1, m) = fma(-m, c1, m).
        m0[q] = _mm256_fnmadd_ps(m0[q], c18, m0[q]);
        v0[q] = _mm256_fnmadd_ps(v0[q], c28, v0[q]);
        const __m256 root = q < kFmaOf4 ? sqrt_fma(v0[q], fallbacks) : _mm256_sqrt_ps(v0[q]);
        w0[q] = _mm256_sub_ps(
            w0[q], _mm256_div_ps(_mm256_mul_ps(m0[q], a8), _mm256_add_ps(root, eps8)));
      }
    }
    for (int q = 0; q < kGroup; ++q) {
      _mm256_storeu_ps(w + o + 8 * q, w0[q]);
      _mm256_storeu_ps(m + o + 8 * q, m0[q]);
      _mm256_storeu_ps(v + o + 8 * q, v0[q]);
    }
  }
}

void alone(float* w, const float* m, const float* v, int64_t n, int64_t k, float eps) {
  const __m256 eps8 = _mm256_set1_ps(eps);
  for (int64_t j = 0; j < k; ++j)
    for (int64_t o = 0; o < n; o += 8) {
      const __m256 q = _mm256_div_ps(_mm256_loadu_ps(m + o),
                                     _mm256_add_ps(_mm256_sqrt_ps(_mm256_loadu_ps(v + o)), eps8));
      _mm256_storeu_ps(w + o, _mm256_sub_ps(_mm256_loadu_ps(w + o), q));
    }
}

}  // namespace

// One timed pass: w, m, v (n each, n a multiple of 32) copied into out (3n: w, m, v), then
// k steps of variant 0..4 (that many of each four vectors with sqrt_fma) or -1 (alone) on
// out, in place. consts = {1 - beta_1, 1 - beta_2, epsilon}; alphas (k,). Returns the pass's
// seconds (the copy not counted), or -1 for a bad variant or size.
extern "C" double paperrepro_divider_pass(int variant, const float* w, const float* m,
                                          const float* v, int64_t n, int64_t k,
                                          const float* alphas, const float* consts, float* out,
                                          int64_t* fallbacks) {
  if (n < 0 || n % (8 * kGroup) != 0 || k < 1 || variant < -1 || variant > kGroup) return -1.0;
  float *W = out, *M = out + n, *V = out + 2 * n;
  std::memcpy(W, w, sizeof(float) * n);
  std::memcpy(M, m, sizeof(float) * n);
  std::memcpy(V, v, sizeof(float) * n);
  const float c1 = consts[0], c2 = consts[1], eps = consts[2];
  const XlaFloatMode mode;
  const auto start = std::chrono::steady_clock::now();
  switch (variant) {
    case -1: alone(W, M, V, n, k, eps); break;
    case 0: catch_up<0>(W, M, V, n, k, alphas, c1, c2, eps, fallbacks); break;
    case 1: catch_up<1>(W, M, V, n, k, alphas, c1, c2, eps, fallbacks); break;
    case 2: catch_up<2>(W, M, V, n, k, alphas, c1, c2, eps, fallbacks); break;
    case 3: catch_up<3>(W, M, V, n, k, alphas, c1, c2, eps, fallbacks); break;
    default: catch_up<4>(W, M, V, n, k, alphas, c1, c2, eps, fallbacks); break;
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// sqrt_fma against vsqrtps for every float32 bit pattern in [lo, hi) (lo a multiple of 8),
// in XLA's mode: the patterns whose roots differ (and the vectors sent to vsqrtps, counted in
// *fallbacks).
extern "C" int64_t paperrepro_divider_check(uint32_t lo, uint32_t hi, int64_t* fallbacks) {
  const XlaFloatMode mode;
  int64_t bad = 0;
  for (uint64_t b = lo; b < hi; b += 8) {
    alignas(32) uint32_t bits[8];
    for (int l = 0; l < 8; ++l) bits[l] = uint32_t(b + l < hi ? b + l : lo);
    const __m256 x = _mm256_load_ps(reinterpret_cast<const float*>(bits));
    const __m256i eq = _mm256_cmpeq_epi32(_mm256_castps_si256(_mm256_sqrt_ps(x)),
                                          _mm256_castps_si256(sqrt_fma(x, fallbacks)));
    bad += 8 - __builtin_popcount(unsigned(_mm256_movemask_ps(_mm256_castsi256_ps(eq))));
  }
  return bad;
}
