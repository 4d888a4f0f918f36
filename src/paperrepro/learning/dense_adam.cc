// Keras' Adam update of one stacked Dense kernel, fused with its gradient: one pass over the
// kernel's weights and moments per step (paperrepro.learning.fused_adam builds and loads it).
//
// With batch size 1 a Dense kernel's gradient is an outer product, g[k,i,j] = a[k,i] * d[k,j]
// (a: the layer's input, d: its bias gradient). XLA computes Keras' update with that product
// inline and contracts multiply-adds into FMAs; this kernel computes the same expressions in
// the same order, so that its weights and moments equal Keras' bit for bit
// (tests/learning/test_fused_adam.py):
//   m' = fma(fma(a, d, -m), 1 - beta_1, m)
//   v' = fma(fma(g, g, -v), 1 - beta_2, v), g = a * d rounded
//   w' = w - (m' * alpha) / (sqrt(v') + epsilon)
// with alpha = lr * sqrt(1 - beta_2^t) / (1 - beta_1^t) as Keras computes it (passed in).
#include <cmath>
#include <cstdint>
#include <immintrin.h>
#include "xla/ffi/api/ffi.h"
namespace ffi = xla::ffi;

// s = {alpha, 1 - beta_1, 1 - beta_2, epsilon}; a (K, n_in), d (K, n_out); w, m, v (K, n_in,
// n_out), updated in place (the outputs alias them).
static ffi::Error DenseAdamImpl(ffi::Buffer<ffi::F32> s, ffi::Buffer<ffi::F32> a,
                                ffi::Buffer<ffi::F32> d, ffi::Buffer<ffi::F32> w,
                                ffi::Buffer<ffi::F32> m, ffi::Buffer<ffi::F32> v,
                                ffi::ResultBuffer<ffi::F32> wo, ffi::ResultBuffer<ffi::F32> mo,
                                ffi::ResultBuffer<ffi::F32> vo) {
  const float alpha = s.typed_data()[0], c1 = s.typed_data()[1], c2 = s.typed_data()[2],
              eps = s.typed_data()[3];
  auto dims = w.dimensions();
  if (dims.size() != 3) return ffi::Error::InvalidArgument("kernel must be (K, n_in, n_out)");
  const int64_t K = dims[0], n_in = dims[1], n_out = dims[2];
  if (s.element_count() != 4 || a.element_count() != size_t(K * n_in) ||
      d.element_count() != size_t(K * n_out) || m.element_count() != w.element_count() ||
      v.element_count() != w.element_count())
    return ffi::Error::InvalidArgument(
        "dense_adam: expected s (4,), a (K, n_in), d (K, n_out) and w, m, v (K, n_in, n_out)");
  const float* pa = a.typed_data();
  const float* pd = d.typed_data();
  const float* pw = w.typed_data();
  const float* pm = m.typed_data();
  const float* pv = v.typed_data();
  float* ow = wo->typed_data();
  float* om = mo->typed_data();
  float* ov = vo->typed_data();
  const __m256 a8 = _mm256_set1_ps(alpha), c18 = _mm256_set1_ps(c1), c28 = _mm256_set1_ps(c2),
               e8 = _mm256_set1_ps(eps);
  for (int64_t k = 0; k < K; ++k) {
    const float* dk = pd + k * n_out;
    for (int64_t i = 0; i < n_in; ++i) {
      const float ai = pa[k * n_in + i];
      const __m256 ai8 = _mm256_set1_ps(ai);
      const int64_t row = (k * n_in + i) * n_out;
      int64_t j = 0;
      for (; j + 8 <= n_out; j += 8) {
        const int64_t x = row + j;
        const __m256 d8 = _mm256_loadu_ps(dk + j), m0 = _mm256_loadu_ps(pm + x),
                     v0 = _mm256_loadu_ps(pv + x), w0 = _mm256_loadu_ps(pw + x);
        const __m256 g = _mm256_mul_ps(ai8, d8);
        const __m256 mi = _mm256_fmadd_ps(_mm256_fmsub_ps(ai8, d8, m0), c18, m0);
        const __m256 vi = _mm256_fmadd_ps(_mm256_fmsub_ps(g, g, v0), c28, v0);
        const __m256 wi = _mm256_sub_ps(
            w0, _mm256_div_ps(_mm256_mul_ps(mi, a8), _mm256_add_ps(_mm256_sqrt_ps(vi), e8)));
        _mm256_storeu_ps(om + x, mi);
        _mm256_storeu_ps(ov + x, vi);
        _mm256_storeu_ps(ow + x, wi);
      }
      for (; j < n_out; ++j) {
        const int64_t x = row + j;
        const float g = ai * dk[j];
        const float mi = std::fmaf(std::fmaf(ai, dk[j], -pm[x]), c1, pm[x]);
        const float vi = std::fmaf(std::fmaf(g, g, -pv[x]), c2, pv[x]);
        om[x] = mi;
        ov[x] = vi;
        ow[x] = pw[x] - (mi * alpha) / (std::sqrt(vi) + eps);
      }
    }
  }
  return ffi::Error::Success();
}

XLA_FFI_DEFINE_HANDLER_SYMBOL(PaperreproDenseAdam, DenseAdamImpl,
                              ffi::Ffi::Bind()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Arg<ffi::Buffer<ffi::F32>>()
                                  .Ret<ffi::Buffer<ffi::F32>>()
                                  .Ret<ffi::Buffer<ffi::F32>>()
                                  .Ret<ffi::Buffer<ffi::F32>>());
