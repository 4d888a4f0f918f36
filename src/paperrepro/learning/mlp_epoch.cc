// Keras' training of a stacked Table-4 MLP, a whole epoch in one call: per step and member the
// forward pass, member_mse_sum's loss, the backward pass and Adam's update of every weight
// (paperrepro.learning.fused_adam builds and loads it; stacked.EpochScan calls it). Every
// operation is XLA's for Keras' step, in XLA's order and with XLA's fused multiply-adds, so
// the weights, moments and losses equal Keras' bit for bit (tests/learning/test_fused_adam.py).
//
// Adam. With batch size 1 a Dense kernel's gradient is an outer product, g[k,i,j] =
// a[k,i] * d[k,j] (a: the layer's input, d: its bias gradient). XLA computes Keras' update
// with that product inline and contracts multiply-adds into FMAs:
//   m' = fma(fma(a, d, -m), 1 - beta_1, m)
//   v' = fma(fma(g, g, -v), 1 - beta_2, v), g = a * d rounded
//   w' = w - (m' * alpha) / (sqrt(v') + epsilon)
// with alpha = lr * sqrt(1 - beta_2^t) / (1 - beta_1^t) as Keras computes it (passed in). A
// hidden layer's bias, from its gradient d as XLA materialises it:
//   m' = fma(d - m, 1 - beta_1, m),  v' = fma(fma(d, d, -v), 1 - beta_2, v)
// The output layer's bias gradient is -(e * c) (e = y - y_pred, c the MSE's scale 2/n), which
// XLA recomputes inside the update and contracts into the first moment's subtraction:
//   m' = fma(fma(-e, c, -m), 1 - beta_1, m),  v' = fma(fma(g, g, -v), 1 - beta_2, v), g = -(e*c)
// The update is bound by the divider (a correctly rounded square root and division per
// weight: benchmarks/adam_floor.py, sqrt_div_alone) and, about as much, by moving the output
// layer's weights and moments between L1 and L2 every step (docs/decisions.md). Rows of a
// kernel fed by a unit that has been off long enough for their first moments to underflow to
// zero ("silent rows", below) are the exception: there the division is exactly +0, and the
// step updates their second moments alone, with the same bits. The forward pass leaves out
// every row of zero input (a ReLU unit off for the sample) whose weights are finite, with the
// same bits (forward).
//
// fused_adam builds it with AVX2 and FMA, or, where the CPU has AVX-512F and AVX-512DQ, with
// those too (PAPERREPRO_AVX512 below): then the output layer's update (rows_step_<F16>) and the
// forward pass (forward_block<F16>) take sixteen floats at a time, the same operations on each
// value, so the same bits, in 0.64 of the time on a CPU whose divider is 512 bits wide.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>
#include <immintrin.h>
#include <xmmintrin.h>

namespace {

struct Adam {
  float alpha, c1, c2, eps;  // alpha, 1 - beta_1, 1 - beta_2, epsilon
};

// The kernel's vectors: eight floats (AVX2) and, in a build with AVX-512, sixteen. Every
// operation is the same IEEE operation on each lane, so the two give the same bits.
#if defined(__AVX512F__) && defined(__AVX512DQ__)
#define PAPERREPRO_AVX512 1
#endif

// Each lane all ones where x is finite, else zero.
inline __m256 finite8(__m256 x) {
  const __m256 abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  return _mm256_cmp_ps(_mm256_and_ps(x, abs), _mm256_set1_ps(3.40282347e38f), _CMP_LE_OQ);
}

struct F8 {
  using T = __m256;
  static constexpr int kLanes = 8;
  static T zero() { return _mm256_setzero_ps(); }
  static T set1(float x) { return _mm256_set1_ps(x); }
  static T broadcast(const float* p) { return _mm256_broadcast_ss(p); }
  static T load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, T x) { _mm256_storeu_ps(p, x); }
  static T add(T a, T b) { return _mm256_add_ps(a, b); }
  static T sub(T a, T b) { return _mm256_sub_ps(a, b); }
  static T mul(T a, T b) { return _mm256_mul_ps(a, b); }
  static T div(T a, T b) { return _mm256_div_ps(a, b); }
  static T sqrt(T a) { return _mm256_sqrt_ps(a); }
  static T fmadd(T a, T b, T c) { return _mm256_fmadd_ps(a, b, c); }
  static T fmsub(T a, T b, T c) { return _mm256_fmsub_ps(a, b, c); }
  static bool finite(T x) { return _mm256_movemask_ps(finite8(x)) == 0xff; }
  // A chunk of a layer's bias gradient, and its eight-lane parts for the backward product.
  struct Grad {
    T d;
  };
  static Grad grad(const float* p) { return {load(p)}; }
  // acc + w * d in eight lanes, lane l taking the chunk's o = l mod 8 in o's order.
  static __m256 backward(T w, const Grad& g, __m256 acc) { return _mm256_fmadd_ps(w, g.d, acc); }
};

#ifdef PAPERREPRO_AVX512
struct F16 {
  using T = __m512;
  static constexpr int kLanes = 16;
  static T zero() { return _mm512_setzero_ps(); }
  static T set1(float x) { return _mm512_set1_ps(x); }
  static T broadcast(const float* p) { return _mm512_set1_ps(*p); }
  static T load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, T x) { _mm512_storeu_ps(p, x); }
  static T add(T a, T b) { return _mm512_add_ps(a, b); }
  static T sub(T a, T b) { return _mm512_sub_ps(a, b); }
  static T mul(T a, T b) { return _mm512_mul_ps(a, b); }
  static T div(T a, T b) { return _mm512_div_ps(a, b); }
  static T sqrt(T a) { return _mm512_sqrt_ps(a); }
  static T fmadd(T a, T b, T c) { return _mm512_fmadd_ps(a, b, c); }
  static T fmsub(T a, T b, T c) { return _mm512_fmsub_ps(a, b, c); }
  static bool finite(T x) {
    const __m512 abs = _mm512_castsi512_ps(_mm512_set1_epi32(0x7fffffff));
    return _mm512_cmp_ps_mask(_mm512_and_ps(x, abs), _mm512_set1_ps(3.40282347e38f),
                              _CMP_LE_OQ) == 0xffff;
  }
  struct Grad {
    T d;
    __m256 lo, hi;
  };
  static Grad grad(const float* p) { return {load(p), _mm256_loadu_ps(p), _mm256_loadu_ps(p + 8)}; }
  // The chunk's two halves into the eight lanes one after the other: o's order.
  static __m256 backward(T w, const Grad& g, __m256 acc) {
    acc = _mm256_fmadd_ps(_mm512_castps512_ps256(w), g.lo, acc);
    return _mm256_fmadd_ps(_mm512_extractf32x8_ps(w, 1), g.hi, acc);
  }
};
#endif

// Keras' weight update, w - (m * alpha) / (sqrt(v) + epsilon), from alpha and epsilon in
// registers.
template <class V>
inline typename V::T weight(typename V::T w, typename V::T m, typename V::T v,
                            typename V::T alpha, typename V::T eps) {
  return V::sub(w, V::div(V::mul(m, alpha), V::add(V::sqrt(v), eps)));
}

struct LayerState {
  int64_t n_in, n_out;
  float *w, *m, *v, *b, *mb, *vb;  // this member's, updated in place
  uint8_t* silent;  // per row (input): 1 while the row is silent, else 0
  uint8_t* finite;  // per row: 1 if its weights are known to be all finite, else 0
  uint16_t* idle;   // per row: steps since its input was last nonzero (wrapping)
};

inline float pairwise8(__m256 acc) {
  // ((l0 + l1) + (l2 + l3)) + ((l4 + l5) + (l6 + l7)) + 0, in registers.
  const __m256 t = _mm256_add_ps(acc, _mm256_permute_ps(acc, 0xb1));  // lanes 2k: l2k + l2k+1
  const __m256 u = _mm256_add_ps(t, _mm256_permute_ps(t, 0x4e));      // lanes 4k: the quads
  const __m128 s = _mm_add_ss(_mm256_castps256_ps128(u), _mm256_extractf128_ps(u, 1));
  return _mm_cvtss_f32(s) + 0.0f;
}

// A kernel's new moments from its gradient's factors, as XLA computes them (see the top).
template <class V>
inline void moments(typename V::T ai, typename V::T d, typename V::T m0, typename V::T v0,
                    typename V::T c1, typename V::T c2, typename V::T& mi, typename V::T& vi) {
  const typename V::T g = V::mul(ai, d);
  mi = V::fmadd(V::fmsub(ai, d, m0), c1, m0);
  vi = V::fmadd(V::fmsub(g, g, v0), c2, v0);
}

// One row's V::kLanes weights at offset x of w, m and v: Adam's update, and with kBackward
// the backward product's FMAs into acc (from the weights before the update).
template <class V, bool kBackward>
inline void row_chunk(float* w, float* m, float* v, int64_t x, const float* ai,
                      const typename V::Grad& g, __m256& acc, typename V::T c1,
                      typename V::T c2, typename V::T alpha, typename V::T eps,
                      typename V::T& wild) {
  using T = typename V::T;
  const T w0 = V::load(w + x), m0 = V::load(m + x), v0 = V::load(v + x);
  if (kBackward) acc = V::backward(w0, g, acc);
  T mi, vi;
  moments<V>(V::broadcast(ai), g.d, m0, v0, c1, c2, mi, vi);
  const T wi = weight<V>(w0, mi, vi, alpha, eps);
  wild = V::add(wild, wi);  // an inf or NaN carries into the sum (so does an overflow)
  V::store(w + x, wi);
  V::store(m + x, mi);
  V::store(v + x, vi);
}

// Rows i0 .. i0 + R - 1 of one member's kernel (n_out a multiple of V::kLanes): Adam's update
// from the gradient's factors a (the layer's input) and d (its bias gradient); with delta (not
// null), first each row's backward product delta[i] = sum_o w[i, o] * d[o] from its weights
// before the update, as XLA's row-major GEMV sums it (its tiles have eight rows; each row's
// sum is the same four at a time): eight lanes of FMAs over o, then their pairwise sum. The
// backward's FMAs ride in the update's loop, which waits on the divider. Rows are
// independent, so any grouping gives the same bits.
template <class V, int R, bool kBackward, int N>
void rows_step_(const LayerState& L, int64_t i0, const float* a, const float* d, float* delta,
                const Adam s) {
  using T = typename V::T;
  // Adam's constants by value, in registers: the loop's stores cannot alias them.
  const T c1 = V::set1(s.c1), c2 = V::set1(s.c2);
  const T alpha = V::set1(s.alpha), eps = V::set1(s.eps);
  const int64_t n = N > 0 ? N : L.n_out;
  // One named sum per row: an array of them is kept in memory, a store per step and row.
  __m256 acc0 = _mm256_setzero_ps(), acc1 = acc0, acc2 = acc0, acc3 = acc0;
  T wild = V::zero();
  const float* ai = a + i0;  // broadcast from memory in the loop: registers for the sums
  float* w = L.w + i0 * n;
  float* m = L.m + i0 * n;
  float* v = L.v + i0 * n;
  for (int64_t o = 0; o < n; o += V::kLanes) {
    const typename V::Grad g = V::grad(d + o);
    row_chunk<V, kBackward>(w, m, v, o, ai, g, acc0, c1, c2, alpha, eps, wild);
    if (R > 1) row_chunk<V, kBackward>(w, m, v, n + o, ai + 1, g, acc1, c1, c2, alpha, eps, wild);
    if (R > 2)
      row_chunk<V, kBackward>(w, m, v, 2 * n + o, ai + 2, g, acc2, c1, c2, alpha, eps, wild);
    if (R > 3)
      row_chunk<V, kBackward>(w, m, v, 3 * n + o, ai + 3, g, acc3, c1, c2, alpha, eps, wild);
  }
  // The rows' weights all finite, or (if one is not) none known to be.
  const uint8_t finite = uint8_t(V::finite(wild));
  for (int r = 0; r < R; ++r) L.finite[i0 + r] = finite;
  if (kBackward) {
    delta[i0] = pairwise8(acc0);
    if (R > 1) delta[i0 + 1] = pairwise8(acc1);
    if (R > 2) delta[i0 + 2] = pairwise8(acc2);
    if (R > 3) delta[i0 + 3] = pairwise8(acc3);
  }
}

// Sixteen at a time where the build and the row stride allow (the stride known: N > 0).
template <int R, bool kBackward, int N>
void rows_step_v(const LayerState& L, int64_t i0, const float* a, const float* d, float* delta,
                 const Adam& s) {
#ifdef PAPERREPRO_AVX512
  if (N > 0 && N % 16 == 0) return rows_step_<F16, R, kBackward, N>(L, i0, a, d, delta, s);
#endif
  rows_step_<F8, R, kBackward, N>(L, i0, a, d, delta, s);
}

template <int R, int N>
void rows_step_n(const LayerState& L, int64_t i0, const float* a, const float* d, float* delta,
                 const Adam& s) {
  if (delta != nullptr)
    rows_step_v<R, true, N>(L, i0, a, d, delta, s);
  else
    rows_step_v<R, false, N>(L, i0, a, d, delta, s);
}

// Table 4's output layer (240 outputs) with its row stride known to the compiler: the rows'
// pointers become one base per array with constant offsets (with a stride known only at run
// time, the loop's twelve row pointers do not fit the registers and are reloaded).
template <int R>
void rows_step(const LayerState& L, int64_t i0, const float* a, const float* d, float* delta,
               const Adam& s) {
  if (L.n_out == 240)
    rows_step_n<R, 240>(L, i0, a, d, delta, s);
  else
    rows_step_n<R, 0>(L, i0, a, d, delta, s);
}

// Silent rows. A row i of a kernel whose input a[i] is zero and whose first moments are all
// zero (a unit of the layer below silent long enough for its moments to underflow), its
// weights finite and its second moments in [0, FLT_MAX], while the layer's bias gradient d is
// finite: its gradient a[i] * d[o] is +-0, the new first moment m' = fma(a*d - m, c1, m) is
// +0, the new second moment is finite and >= 0, and with epsilon > 0 the denominator
// sqrt(v') + epsilon is finite and positive. The division (m' * alpha) / (sqrt(v') + epsilon)
// is then +0 and w' = w - +0 = w, bit for bit: the update needs no divider, and only the
// second moments change. The row's backward product is masked away (a[i] = max(p, 0) + 0 is
// +0 only where the pre-activation p <= 0), and the forward pass leaves it out as it does any
// row of zero input and finite weights (forward, below). A row's first silent step is computed in
// full (silent_entry_step) and marks it; while a[i] stays zero its later steps update the
// second moments alone (silent_step); any other step clears the mark.

// Whether row i can start being silent: its first moments +-0 (bits: a denormal counts as
// nonzero, though DAZ reads it as 0), its second moments in [0, FLT_MAX], its weights finite.
bool silent_row(const LayerState& L, int64_t i) {
  const int64_t n = L.n_out;
  const float* w = L.w + i * n;
  const float* m = L.m + i * n;
  const float* v = L.v + i * n;
  const __m256i magnitude = _mm256_set1_epi32(0x7fffffff);
  const __m256 zero = _mm256_setzero_ps(), top = _mm256_set1_ps(3.40282347e38f);
  for (int64_t o = 0; o < n; o += 8) {
    if (!_mm256_testz_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(m + o)),
                            magnitude))
      return false;
    const __m256 v8 = _mm256_loadu_ps(v + o);
    const __m256 ok = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps(v8, zero, _CMP_GE_OQ), _mm256_cmp_ps(v8, top, _CMP_LE_OQ)),
        finite8(_mm256_loadu_ps(w + o)));
    if (_mm256_movemask_ps(ok) != 0xff) return false;
  }
  return true;
}

// A silent row's first step: every moment and weight as rows_step computes them (the weights
// come out unchanged), and the mark.
void silent_entry_step(const LayerState& L, int64_t i, const float* a, const float* d,
                       const Adam& s) {
  const __m256 c18 = _mm256_set1_ps(s.c1), c28 = _mm256_set1_ps(s.c2);
  const __m256 alpha = _mm256_set1_ps(s.alpha), ai8 = _mm256_set1_ps(a[i]);
  const int64_t n = L.n_out;
  float* w = L.w + i * n;
  float* m = L.m + i * n;
  float* v = L.v + i * n;
  for (int64_t o = 0; o < n; o += 8) {
    const __m256 d8 = _mm256_loadu_ps(d + o);
    const __m256 w0 = _mm256_loadu_ps(w + o), m0 = _mm256_loadu_ps(m + o),
                 v0 = _mm256_loadu_ps(v + o);
    __m256 mi, vi;
    moments<F8>(ai8, d8, m0, v0, c18, c28, mi, vi);
    _mm256_storeu_ps(w + o, _mm256_sub_ps(w0, _mm256_mul_ps(mi, alpha)));
    _mm256_storeu_ps(m + o, mi);
    _mm256_storeu_ps(v + o, vi);
  }
  L.silent[i] = 1;
  L.finite[i] = 1;  // checked by silent_row, and unchanged
}

// A marked row's later steps: the second moments alone (the first stay +0, the weights as
// they are).
void silent_step(const LayerState& L, int64_t i, const float* a, const float* d,
                 const Adam& s) {
  const __m256 c28 = _mm256_set1_ps(s.c2), ai8 = _mm256_set1_ps(a[i]);
  const int64_t n = L.n_out;
  float* v = L.v + i * n;
  for (int64_t o = 0; o < n; o += 8) {
    const __m256 g = _mm256_mul_ps(ai8, _mm256_loadu_ps(d + o));
    const __m256 v0 = _mm256_loadu_ps(v + o);
    _mm256_storeu_ps(v + o, _mm256_fmadd_ps(_mm256_fmsub_ps(g, g, v0), c28, v0));
  }
}

// Whether all n values of x (a multiple of 8) are finite.
bool all_finite(const float* x, int64_t n) {
  __m256 ok = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  for (int64_t j = 0; j < n; j += 8) ok = _mm256_and_ps(ok, finite8(_mm256_loadu_ps(x + j)));
  return _mm256_movemask_ps(ok) == 0xff;
}

// A row is probed (silent_row) at its first idle step of a call (its state may come from
// anywhere), then once in kProbe steps of a zero input: its first moments underflow only after
// hundreds of such steps (each scales them by beta_1), and probing a row that is not silent,
// in every step it is idle, would cost more than silence saves.
constexpr uint16_t kProbe = 16;

// Every row of one member's kernel, four at a time: silent rows without the divider, the
// others together, each run of them in one loop (n_in a multiple of 4).
void kernel_step(const LayerState& L, const float* a, const float* d, float* delta,
                 const Adam& s) {
  const bool may_skip = s.eps > 0.0f && all_finite(d, L.n_out);
  for (int64_t i0 = 0; i0 < L.n_in; i0 += 4) {
    unsigned candidates = 0;
    for (int r = 0; r < 4; ++r) {  // without branches: a[i] == 0 is the data's coin
      const int64_t i = i0 + r;
      const unsigned idle = unsigned(may_skip) & unsigned(a[i] == 0.0f);
      L.idle[i] = uint16_t((L.idle[i] + 1u) * idle);
      L.silent[i] = uint8_t(L.silent[i] & idle);
      candidates |= (idle & (unsigned(L.silent[i]) | unsigned(L.idle[i] % kProbe == 0))) << r;
    }
    if (candidates == 0) {
      rows_step<4>(L, i0, a, d, delta, s);
      continue;
    }
    bool busy[4];
    for (int r = 0; r < 4; ++r) {
      const int64_t i = i0 + r;
      busy[r] = !(candidates >> r & 1u) || !(L.silent[i] || silent_row(L, i));
      if (busy[r]) continue;
      if (L.silent[i])  // delta[i], left as it is, is masked to +0 by the caller
        silent_step(L, i, a, d, s);
      else
        silent_entry_step(L, i, a, d, s);
    }
    for (int r = 0; r < 4;) {  // each run of busy rows together
      int len = 0;
      while (r + len < 4 && busy[r + len]) ++len;
      switch (len) {
        case 4: rows_step<4>(L, i0 + r, a, d, delta, s); break;
        case 3: rows_step<3>(L, i0 + r, a, d, delta, s); break;
        case 2: rows_step<2>(L, i0 + r, a, d, delta, s); break;
        case 1: rows_step<1>(L, i0 + r, a, d, delta, s); break;
        default: break;
      }
      r += len + 1;
    }
  }
}

// One member's bias (n values, a multiple of 8) in place, from its gradient d, or, for the
// output layer (e not null), from e and the scale c: the gradient -(e * c).
void bias_step(int64_t n, const float* d, const float* e, float c, float* w, float* m, float* v,
               const Adam& s) {
  const __m256 c18 = _mm256_set1_ps(s.c1), c28 = _mm256_set1_ps(s.c2), c8 = _mm256_set1_ps(c);
  const __m256 alpha8 = _mm256_set1_ps(s.alpha), eps8 = _mm256_set1_ps(s.eps);
  const __m256 sign = _mm256_set1_ps(-0.0f);
  for (int64_t j = 0; j < n; j += 8) {
    const __m256 m0 = _mm256_loadu_ps(m + j), v0 = _mm256_loadu_ps(v + j);
    __m256 g, dm;
    if (e != nullptr) {
      const __m256 e8 = _mm256_loadu_ps(e + j);
      g = _mm256_xor_ps(_mm256_mul_ps(e8, c8), sign);
      dm = _mm256_fnmsub_ps(e8, c8, m0);  // -(e * c) - m, one rounding
    } else {
      g = _mm256_loadu_ps(d + j);
      dm = _mm256_sub_ps(g, m0);
    }
    const __m256 mi = _mm256_fmadd_ps(dm, c18, m0);
    const __m256 vi = _mm256_fmadd_ps(_mm256_fmsub_ps(g, g, v0), c28, v0);
    _mm256_storeu_ps(w + j, weight<F8>(_mm256_loadu_ps(w + j), mi, vi, alpha8, eps8));
    _mm256_storeu_ps(m + j, mi);
    _mm256_storeu_ps(v + j, vi);
  }
}

// ---------------------------------------------------------------- the epoch
//
// A stacked MLP of L layers (ReLU hidden layers, a linear output), per step as XLA's program
// for Keras' step computes it:
// - a layer's output z[o] = sum_i w[i,o] * a[i], one FMA after another in i from 0 (XLA's
//   column-major GEMV); then z + b, and max(., 0) in hidden layers;
// - the backward product delta[i] = sum_o w[i,o] * d[o] (XLA's row-major GEMV: eight lanes,
//   lane l summing o = l mod 8 by FMAs, then ((l0+l1)+(l2+l3))+((l4+l5)+(l6+l7)), + 0), with
//   the weights before the step's update; a hidden layer's bias gradient is delta where the
//   layer's pre-activation is > 0, else 0;
// - the loss: the squared errors summed in eight windows of `window` (zero-padded by `pad` at
//   both ends), the windows' sums added in order, then total = fma(sum, 1/n, total).
// Members are independent, so each runs its whole epoch in turn (its weights and moments
// stay in the core's cache).

// z[o0 + L c + j] = sum_i w[i, o0 + L c + j] * a[i] over the n rows i in `used` (ascending),
// c < NC, L = V::kLanes: sequential FMAs in i, NC chains of L outputs side by side (one chain
// alone would wait on each FMA's latency).
template <class V, int NC>
void forward_block(const LayerState& L, const float* a, const int32_t* used, int64_t n,
                   int64_t o0, float* z) {
  typename V::T acc[NC];
#pragma GCC unroll 8
  for (int c = 0; c < NC; ++c) acc[c] = V::zero();
  for (int64_t k = 0; k < n; ++k) {
    const int64_t i = used[k];
    const float* row = L.w + i * L.n_out + o0;
    const typename V::T ai = V::set1(a[i]);
#pragma GCC unroll 8
    for (int c = 0; c < NC; ++c) acc[c] = V::fmadd(V::load(row + V::kLanes * c), ai, acc[c]);
  }
#pragma GCC unroll 8
  for (int c = 0; c < NC; ++c) V::store(z + o0 + V::kLanes * c, acc[c]);
}

// Outputs o0 onwards in blocks of up to eight chains of V::kLanes, while a whole chain fits;
// returns the first output left.
template <class V>
int64_t forward_blocks(const LayerState& L, const float* a, const int32_t* used, int64_t n,
                       int64_t o0, float* z) {
  constexpr int64_t kBlock = 8 * V::kLanes;
  int64_t o = o0;
  for (; o + kBlock <= L.n_out; o += kBlock) forward_block<V, 8>(L, a, used, n, o, z);
  switch ((L.n_out - o) / V::kLanes) {
    case 7: forward_block<V, 7>(L, a, used, n, o, z); break;
    case 6: forward_block<V, 6>(L, a, used, n, o, z); break;
    case 5: forward_block<V, 5>(L, a, used, n, o, z); break;
    case 4: forward_block<V, 4>(L, a, used, n, o, z); break;
    case 3: forward_block<V, 3>(L, a, used, n, o, z); break;
    case 2: forward_block<V, 2>(L, a, used, n, o, z); break;
    case 1: forward_block<V, 1>(L, a, used, n, o, z); break;
    default: break;
  }
  return o + (L.n_out - o) / V::kLanes * V::kLanes;
}

// z = w^T a for a layer of n_out = 8 * chunks outputs, without the rows whose input is zero
// and whose weights are all finite (L.finite): such a row's term fma(w, 0, z) = z + (+-0) is
// z, but where z is -0 and the product +0 (it gives +0). A partial sum is -0 only where a negative
// result below FLT_MIN was flushed to zero, and from there on the two sums differ at most in
// the sign of a zero; so an output that comes out nonzero is XLA's. A hidden layer's zero
// pre-activation is seen only by max(z + b, 0) + 0 and by the mask z + b > 0, which do not
// tell -0 from +0; the output layer's (signed_zeros) goes on into y - y_pred, so there each
// chunk of outputs with a zero among them is summed again over every row.
// used: n_in ints of scratch.
void forward(const LayerState& L, const float* a, float* z, int32_t* used, bool signed_zeros) {
  int64_t n = 0;
  for (int64_t i = 0; i < L.n_in; ++i) {
    used[n] = int32_t(i);
    n += !(L.finite[i] && a[i] == 0.0f);
  }
  int64_t o = 0;
#ifdef PAPERREPRO_AVX512
  o = forward_blocks<F16>(L, a, used, n, o, z);
#endif
  forward_blocks<F8>(L, a, used, n, o, z);
  if (!signed_zeros || n == L.n_in) return;
  const __m256 zero = _mm256_setzero_ps();
  for (int64_t c = 0; c < L.n_out; c += 8) {
    if (_mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(z + c), zero, _CMP_EQ_OQ)) == 0)
      continue;
    __m256 acc = zero;
    for (int64_t i = 0; i < L.n_in; ++i)
      acc = _mm256_fmadd_ps(_mm256_loadu_ps(L.w + i * L.n_out + c), _mm256_set1_ps(a[i]), acc);
    _mm256_storeu_ps(z + c, acc);
  }
}

// r[c] lane w <- r[w] lane c: an 8x8 transpose.
inline void transpose8(__m256* r) {
  const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
  const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
  const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
  const __m256 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
  const __m256 u0 = _mm256_shuffle_ps(t0, t2, 0x44), u1 = _mm256_shuffle_ps(t0, t2, 0xee);
  const __m256 u2 = _mm256_shuffle_ps(t1, t3, 0x44), u3 = _mm256_shuffle_ps(t1, t3, 0xee);
  const __m256 u4 = _mm256_shuffle_ps(t4, t6, 0x44), u5 = _mm256_shuffle_ps(t4, t6, 0xee);
  const __m256 u6 = _mm256_shuffle_ps(t5, t7, 0x44), u7 = _mm256_shuffle_ps(t5, t7, 0xee);
  r[0] = _mm256_permute2f128_ps(u0, u4, 0x20);
  r[1] = _mm256_permute2f128_ps(u1, u5, 0x20);
  r[2] = _mm256_permute2f128_ps(u2, u6, 0x20);
  r[3] = _mm256_permute2f128_ps(u3, u7, 0x20);
  r[4] = _mm256_permute2f128_ps(u0, u4, 0x31);
  r[5] = _mm256_permute2f128_ps(u1, u5, 0x31);
  r[6] = _mm256_permute2f128_ps(u2, u6, 0x31);
  r[7] = _mm256_permute2f128_ps(u3, u7, 0x31);
}

// One step of one member: rows x (n_in of the first layer), y (n_out of the last).
void member_step(LayerState* layers, int64_t n_layers, const float* x, const float* y,
                 const Adam& s, float c, int64_t window, int64_t pad, float inv_n,
                 float* total, float* buf, int32_t* used) {
  // buf holds, per layer, its input a (n_in) then pre-activation p (n_out) and gradient d.
  float* a[8];
  float* p[8];
  float* d[8];
  float* at = buf;
  for (int64_t l = 0; l < n_layers; ++l) {
    a[l] = at;
    at += layers[l].n_in;
    p[l] = at;
    at += layers[l].n_out;
    d[l] = at;
    at += layers[l].n_out;
  }
  float* e = at;  // y - y_pred
  float* q = e + layers[n_layers - 1].n_out;  // squared errors, zero-padded for the loss
  const __m256 zero = _mm256_setzero_ps();
  for (int64_t i = 0; i < layers[0].n_in; ++i) a[0][i] = x[i];
  for (int64_t l = 0; l < n_layers; ++l) {  // every n_out is a multiple of 8
    const LayerState& L = layers[l];
    forward(L, a[l], p[l], used, l + 1 == n_layers);
    for (int64_t o = 0; o < L.n_out; o += 8) {
      const __m256 z = _mm256_add_ps(_mm256_loadu_ps(p[l] + o), _mm256_loadu_ps(L.b + o));
      _mm256_storeu_ps(p[l] + o, z);
      // max(0, z) keeps a NaN; + 0 makes a -0 into +0, as XLA's maximum(z, 0).
      if (l + 1 < n_layers) _mm256_storeu_ps(a[l + 1] + o, _mm256_add_ps(_mm256_max_ps(zero, z), zero));
    }
  }
  const LayerState& out = layers[n_layers - 1];
  const int64_t n = out.n_out;
  const float* y_pred = p[n_layers - 1];
  float* g = d[n_layers - 1];
  const __m256 c8 = _mm256_set1_ps(c), sign = _mm256_set1_ps(-0.0f);
  for (int64_t j = 0; j < pad; ++j) q[j] = q[pad + n + j] = 0.0f;
  for (int64_t o = 0; o < n; o += 8) {
    const __m256 e8 = _mm256_sub_ps(_mm256_loadu_ps(y + o), _mm256_loadu_ps(y_pred + o));
    _mm256_storeu_ps(e + o, e8);
    _mm256_storeu_ps(q + pad + o, _mm256_mul_ps(e8, e8));
    _mm256_storeu_ps(g + o, _mm256_xor_ps(_mm256_mul_ps(e8, c8), sign));  // -(e * c)
  }
  // The loss: each of the eight windows' sums in order, side by side (lane w window w's),
  // then the windows' sums in order (paperrepro_mlp_epoch checks that there are eight, of a
  // multiple of 8 values each). Eight values of each window at a time, transposed.
  __m256 acc = zero;
  for (int64_t j = 0; j < window; j += 8) {
    __m256 r[8];
    for (int w = 0; w < 8; ++w) r[w] = _mm256_loadu_ps(q + w * window + j);
    transpose8(r);
    for (int c = 0; c < 8; ++c) acc = _mm256_add_ps(acc, r[c]);
  }
  alignas(32) float parts[8];
  _mm256_store_ps(parts, acc);
  float sum = 0.0f;
  for (int64_t w = 0; w < 8; ++w) sum = sum + parts[w];
  *total = std::fmaf(sum, inv_n, *total);
  for (int64_t l = n_layers - 1; l >= 0; --l) {
    const LayerState& L = layers[l];
    float* below = l > 0 ? d[l - 1] : nullptr;  // delta of the layer below, then its gradient
    kernel_step(L, a[l], d[l], below, s);
    bias_step(L.n_out, d[l], l == n_layers - 1 ? e : nullptr, c, L.b, L.mb, L.vb, s);
    if (below != nullptr)
      for (int64_t i = 0; i < L.n_in; i += 8) {
        const __m256 keep = _mm256_cmp_ps(_mm256_loadu_ps(p[l - 1] + i), zero, _CMP_GT_OQ);
        _mm256_storeu_ps(below + i, _mm256_and_ps(keep, _mm256_loadu_ps(below + i)));
      }
  }
}

constexpr int64_t kStatePerLayer = 6;  // w, m, v, b, mb, vb

// The error of a call, into the caller's buffer (one line).
int refuse(char* error, int64_t size, const char* message) {
  if (error != nullptr && size > 0) {
    int64_t i = 0;
    for (; message[i] != '\0' && i + 1 < size; ++i) error[i] = message[i];
    error[i] = '\0';
  }
  return 1;
}

// The floating-point mode XLA's CPU programs run in, for the kernel's call: denormal results
// flushed to zero and denormal inputs read as zero, rounding to nearest (Keras' step under
// XLA gives these bits); the caller's mode back at the end.
class XlaFloatMode {
 public:
  XlaFloatMode() : saved_(_mm_getcsr()) {
    _mm_setcsr((saved_ & ~(_MM_ROUND_MASK | _MM_FLUSH_ZERO_MASK | kDenormalsZero)) |
               _MM_ROUND_NEAREST | _MM_FLUSH_ZERO_ON | kDenormalsZero);
  }
  ~XlaFloatMode() { _mm_setcsr(saved_); }

 private:
  static constexpr unsigned kDenormalsZero = 0x0040;  // MXCSR's DAZ bit
  unsigned saved_;
};

}  // namespace

// One epoch of a stacked MLP, in place (paperrepro.learning.fused_adam.mlp_epoch checks the
// arrays and calls it). consts = {1 - beta_1, 1 - beta_2, epsilon, c, 1/n}; window, pad: the
// loss's reduction; alpha (steps,) per step; rows (steps, K) the members' samples of each step
// in X (n_rows, n_in) and Y (n_rows, n_out); dims (n_layers, 2) each layer's n_in, n_out; state
// 6 per layer, w, m, v (K, n_in, n_out) and b, mb, vb (K, n_out), updated in place; losses (K,)
// each member's summed loss. Returns 0, or 1 with a one-line message in error.
extern "C" int paperrepro_mlp_epoch(const float* consts, int64_t window, int64_t pad,
                                    const float* alpha, int64_t steps, int64_t K,
                                    const int32_t* rows, const float* X, const float* Y,
                                    int64_t n_rows, int64_t n_layers, const int64_t* dims,
                                    float* const* state, float* losses, char* error,
                                    int64_t error_size) {
  if (n_layers < 1 || n_layers > 8 || steps < 0 || K < 1 || window < 1 || pad < 0)
    return refuse(error, error_size,
                  "mlp_epoch: expected 1 to 8 layers, steps >= 0, K >= 1, window >= 1, pad >= 0");
  LayerState layers[8];
  for (int64_t l = 0; l < n_layers; ++l) {
    layers[l].n_in = dims[2 * l];
    layers[l].n_out = dims[2 * l + 1];
    if (layers[l].n_out < 8 || layers[l].n_out % 8 != 0 || layers[l].n_in < 4 ||
        layers[l].n_in % 4 != 0 || (l > 0 && layers[l - 1].n_out != layers[l].n_in))
      return refuse(error, error_size,
                    "mlp_epoch: layers must chain, with multiples of 4 inputs and of 8 outputs");
  }
  const int64_t n_in = layers[0].n_in, n_out = layers[n_layers - 1].n_out;
  if (n_out + 2 * pad != 8 * window || window % 8 != 0)
    return refuse(error, error_size,
                  "mlp_epoch: the loss's windows must be eight of a multiple of 8 values: "
                  "n_out + 2 * pad == 8 * window, window % 8 == 0");
  for (int64_t t = 0; t < steps * K; ++t)
    if (rows[t] < 0 || rows[t] >= n_rows)
      return refuse(error, error_size, "mlp_epoch: a row index is out of range");
  const Adam base{0.0f, consts[0], consts[1], consts[2]};
  const float c = consts[3], inv_n = consts[4];
  int64_t per_member = 0;
  for (int64_t l = 0; l < n_layers; ++l) per_member += layers[l].n_in + 2 * layers[l].n_out;
  std::vector<float> buf(size_t(per_member + 2 * n_out + 2 * pad + 64));
  int64_t rows_total = 0;
  for (int64_t l = 0; l < n_layers; ++l) rows_total += layers[l].n_in;
  std::vector<uint8_t> silent(static_cast<size_t>(rows_total));
  std::vector<uint16_t> idle(static_cast<size_t>(rows_total));
  std::vector<uint8_t> finite(static_cast<size_t>(rows_total));
  std::vector<int32_t> used(static_cast<size_t>(rows_total));  // any layer's n_in fits
  const XlaFloatMode mode;
  for (int64_t k = 0; k < K; ++k) {
    std::fill(silent.begin(), silent.end(), uint8_t(0));
    std::fill(idle.begin(), idle.end(), uint16_t(kProbe - 1));  // probe at its first idle step
    uint8_t* marks = silent.data();
    uint16_t* counts = idle.data();
    uint8_t* finites = finite.data();
    LayerState member[8];
    for (int64_t l = 0; l < n_layers; ++l) {
      const int64_t ni = layers[l].n_in, no = layers[l].n_out;
      float* const* at = state + kStatePerLayer * l;
      member[l] = {ni,
                   no,
                   at[0] + k * ni * no,
                   at[1] + k * ni * no,
                   at[2] + k * ni * no,
                   at[3] + k * no,
                   at[4] + k * no,
                   at[5] + k * no,
                   marks,
                   finites,
                   counts};
      for (int64_t i = 0; i < ni; ++i)  // as the state comes in
        finites[i] = uint8_t(all_finite(member[l].w + i * no, no));
      marks += ni;
      finites += ni;
      counts += ni;
    }
    losses[k] = 0.0f;
    for (int64_t t = 0; t < steps; ++t) {
      Adam s = base;
      s.alpha = alpha[t];
      const int64_t row = rows[t * K + k];
      if (t + 1 < steps) {  // the next step's sample (a random row of X and Y) on its way
        const int64_t next = rows[(t + 1) * K + k];
        const char* y_next = reinterpret_cast<const char*>(Y + next * n_out);
        for (int64_t b = 0; b < n_out * int64_t(sizeof(float)); b += 64)
          _mm_prefetch(y_next + b, _MM_HINT_T0);
        _mm_prefetch(reinterpret_cast<const char*>(X + next * n_in), _MM_HINT_T0);
      }
      member_step(member, n_layers, X + row * n_in, Y + row * n_out, s, c, window, pad, inv_n,
                  losses + k, buf.data(), used.data());
    }
  }
  return 0;
}
