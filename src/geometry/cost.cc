#include "geometry/cost.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstring>

#include "geometry/gravity_prior.h"
#include "geometry/lanes.h"
#include "simd/dispatch.h"

// The per-point kernels (build_cost's sums, eq1_cost) are compiled three times on x86-64 Linux
// with GCC (AVX-512 + FMA, AVX2 + FMA and the baseline SSE2, chosen once at run time). The AVX
// copies contract a * b + c into FMAs (fp-contract=fast below); all sum in the same fixed order
// (kLanes partial sums per accumulator, lane l taking the points i = l mod kLanes, combined by one
// fixed tree). So the results are bit-identical on one machine (same input, any thread count,
// batch or single: README "Determinism"); between CPU families (a copy with FMA or without) they
// may differ in the last bits (tests/cpp/test_cost.cc checks every copy against long double).
#ifdef SOSPNP_SIMD_X86
#define SOSPNP_COST_DISPATCH 1
#define SOSPNP_T512 __attribute__((target("avx512f,avx512dq,avx512vl,avx512bw,fma")))
#define SOSPNP_T256 __attribute__((target("avx2,fma")))
#endif

namespace sospnp::detail {

namespace {
constexpr int kLanes = 8;   // partial sums per accumulator (one AVX-512 register of doubles)
constexpr int kChunk = 64;  // points per pass of build_cost's structure-of-arrays scratch
// |b|^2 in this range: w u u^T = w b b^T / |b|^2 and the residual x - b (b^T x) / |b|^2 directly;
// outside it (|b|^2 would overflow or lose bits to underflow), by unit() (rare).
constexpr double kNormLo = 1e-280, kNormHi = 1e280;

// alpha = w (sym(u u^T)), w and beta = (sym(p p^T), p) of one chunk, one row per entry.
struct CostChunk {
  alignas(64) double alpha[6][kChunk];
  alignas(64) double w[kChunk];
  alignas(64) double beta[9][kChunk];
};

// Sums of one chunk: acc[a][j][l] += sum over its points k = l mod kLanes of alpha_a beta_j, with
// alpha_6 = w and beta_9 = 1 (a < 7, j < 10).
using CostSums = double[7][10][kLanes];

// Combines the lanes of acc in a fixed order.
double lane_sum(const double* v) { return ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7])); }
}  // namespace

namespace kernels {
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
// no-trapping-math: lets the compiler evaluate both arms of the selects below (it changes no value).
#pragma GCC optimize("fp-contract=fast", "no-trapping-math")
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // Lanes in always-inline helpers only: no call ABI
#elif defined(__clang__)
#pragma clang fp contract(fast)
#endif

#define SOSPNP_INLINE SOSPNP_ALWAYS_INLINE

template <bool Weighted>
SOSPNP_INLINE int fill_cost_chunk_impl(const double* __restrict X, const double* __restrict U,
                                       const double* __restrict W, double wmax, int m, const double* o,
                                       CostChunk& __restrict c, int* __restrict suspect) {
  int odd = 0, bad = 0;
  const double o0 = o[0], o1 = o[1], o2 = o[2];
  for (int k = 0; k < kChunk; ++k) {
    const double x = X[3 * k], y = X[3 * k + 1], z = X[3 * k + 2];
    const double ux = U[3 * k], uy = U[3 * k + 1], uz = U[3 * k + 2];
    // The values' checks of every point, weighted or not: v - v is 0 exactly iff v is finite.
    const double fin = ((x - x) + (y - y)) + ((z - z) + ((ux - ux) + ((uy - uy) + (uz - uz))));
    const double bb_raw = ux * ux + uy * uy + uz * uz;  // 0 iff b = 0 or |b|^2 underflows
    bad += (k < m) & !((fin == 0) & (bb_raw > 0));
    const double wk = Weighted ? W[k] / wmax : 1.0;
    const bool use = (k < m) & (wk > 0);  // a zero-weight point contributes nothing, whatever its values
    const double px = use ? x - o0 : 0.0, py = use ? y - o1 : 0.0, pz = use ? z - o2 : 0.0;
    const double bx = use ? ux : 1.0, by = use ? uy : 0.0, bz = use ? uz : 0.0;
    const double bb = bx * bx + by * by + bz * bz;
    const double s = use ? wk / bb : 0.0;
    odd += use & !((bb >= kNormLo) & (bb <= kNormHi));
    c.alpha[0][k] = s * (bx * bx);
    c.alpha[1][k] = s * (bx * by);
    c.alpha[2][k] = s * (bx * bz);
    c.alpha[3][k] = s * (by * by);
    c.alpha[4][k] = s * (by * bz);
    c.alpha[5][k] = s * (bz * bz);
    c.w[k] = use ? wk : 0.0;
    c.beta[0][k] = px * px;
    c.beta[1][k] = px * py;
    c.beta[2][k] = px * pz;
    c.beta[3][k] = py * py;
    c.beta[4][k] = py * pz;
    c.beta[5][k] = pz * pz;
    c.beta[6][k] = px;
    c.beta[7][k] = py;
    c.beta[8][k] = pz;
  }
  *suspect = bad;
  return odd;
}

// kLanes doubles as one value: the compiler lowers its operations to the clone's registers (one
// AVX-512 register, two AVX2 or four SSE2 ones), lane by lane, the same values in every clone.
static_assert(kLanes == 8, "lanes.h: V8");
using Lanes = lanes::V8;

SOSPNP_INLINE Lanes load(const double* p) { return lanes::loadv<Lanes>(p); }
SOSPNP_INLINE void store(double* p, const Lanes& v) { lanes::storev(p, v); }
// Half of the lanes (4 doubles): the AVX2 and SSE2 clones sum lanes 0-3, then lanes 4-7 (their 16
// registers cannot hold the 7 accumulators of all 8 lanes); each lane's sums are the same.
using HalfLanes = lanes::V4;

using lanes::loadv;
using lanes::storev;

#ifdef SOSPNP_COST_DISPATCH
#define SOSPNP_INLINE512 SOSPNP_T512 inline __attribute__((always_inline))
SOSPNP_INLINE512 __mmask8 lanes_below(int m) { return m >= 8 ? 0xFF : m <= 0 ? 0 : (1u << m) - 1; }

// fill_cost_chunk_impl on 8 points at a time in AVX-512 registers: the same formulas.
template <bool Weighted>
SOSPNP_INLINE512 int fill_cost_chunk_lanes(const double* __restrict X, const double* __restrict U,
                                           const double* __restrict W, double wmax, int m, const double* o,
                                           CostChunk& __restrict c, int* __restrict suspect) {
  int bad = 0, odd = 0;
  const __m512d o0 = _mm512_set1_pd(o[0]), o1 = _mm512_set1_pd(o[1]), o2 = _mm512_set1_pd(o[2]);
  const __m512d zero = _mm512_setzero_pd(), one = _mm512_set1_pd(1.0), wm = _mm512_set1_pd(wmax);
  const __m512d lo = _mm512_set1_pd(kNormLo), hi = _mm512_set1_pd(kNormHi);
  for (int k = 0; k < kChunk; k += 8) {
    __m512d x, y, z, ux, uy, uz;
    lanes::deinterleave512(X + 3 * k, x, y, z);
    lanes::deinterleave512(U + 3 * k, ux, uy, uz);
    const __mmask8 inside = lanes_below(m - k);
    const __m512d fin = ((x - x) + (y - y)) + ((z - z) + ((ux - ux) + ((uy - uy) + (uz - uz))));
    const __m512d bb_raw = ux * ux + uy * uy + uz * uz;
    const __mmask8 ok =
        _mm512_cmp_pd_mask(fin, zero, _CMP_EQ_OQ) & _mm512_cmp_pd_mask(bb_raw, zero, _CMP_GT_OQ);
    bad += __builtin_popcount(inside & ~ok & 0xFF);
    const __m512d wk = Weighted ? _mm512_loadu_pd(W + k) / wm : one;
    const __mmask8 use = inside & _mm512_cmp_pd_mask(wk, zero, _CMP_GT_OQ);
    const __m512d px = _mm512_maskz_sub_pd(use, x, o0), py = _mm512_maskz_sub_pd(use, y, o1),
                  pz = _mm512_maskz_sub_pd(use, z, o2);
    const __m512d bx = _mm512_mask_blend_pd(use, one, ux), by = _mm512_maskz_mov_pd(use, uy),
                  bz = _mm512_maskz_mov_pd(use, uz);
    const __m512d bb = bx * bx + by * by + bz * bz;
    const __m512d s = _mm512_maskz_div_pd(use, wk, bb);
    const __mmask8 normal = _mm512_cmp_pd_mask(bb, lo, _CMP_GE_OQ) & _mm512_cmp_pd_mask(bb, hi, _CMP_LE_OQ);
    odd += __builtin_popcount(use & ~normal & 0xFF);
    _mm512_store_pd(c.alpha[0] + k, s * (bx * bx));
    _mm512_store_pd(c.alpha[1] + k, s * (bx * by));
    _mm512_store_pd(c.alpha[2] + k, s * (bx * bz));
    _mm512_store_pd(c.alpha[3] + k, s * (by * by));
    _mm512_store_pd(c.alpha[4] + k, s * (by * bz));
    _mm512_store_pd(c.alpha[5] + k, s * (bz * bz));
    _mm512_store_pd(c.w + k, _mm512_maskz_mov_pd(use, wk));
    _mm512_store_pd(c.beta[0] + k, px * px);
    _mm512_store_pd(c.beta[1] + k, px * py);
    _mm512_store_pd(c.beta[2] + k, px * pz);
    _mm512_store_pd(c.beta[3] + k, py * py);
    _mm512_store_pd(c.beta[4] + k, py * pz);
    _mm512_store_pd(c.beta[5] + k, pz * pz);
    _mm512_store_pd(c.beta[6] + k, px);
    _mm512_store_pd(c.beta[7] + k, py);
    _mm512_store_pd(c.beta[8] + k, pz);
  }
  *suspect = bad;
  return odd;
}
#endif

// Fills the chunk with its kChunk points of X, U (packed columns x, y, z; all kChunk readable),
// W (null: unit weights; else the raw weights, divided here by wmax), shifted by o. Points
// k >= m and zero-weight points get alpha = w = beta = 0. Returns the number of points in use
// whose |b|^2 leaves [kNormLo, kNormHi] (their alpha is left for the caller to redo); *suspect:
// the number of points k < m with a non-finite coordinate or |b|^2 = 0 (b = 0 or underflow).
#define SOSPNP_FILL_BODY                                                 \
  return W ? fill_cost_chunk_impl<true>(X, U, W, wmax, m, o, c, suspect) \
           : fill_cost_chunk_impl<false>(X, U, nullptr, 1.0, m, o, c, suspect);
int fill_cost_chunk_base(const double* X, const double* U, const double* W, double wmax, int m,
                         const double* o, CostChunk& c, int* suspect){SOSPNP_FILL_BODY}
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T256 int fill_cost_chunk_256(const double* X, const double* U, const double* W, double wmax, int m,
                                    const double* o, CostChunk& c, int* suspect){SOSPNP_FILL_BODY} SOSPNP_T512
    int fill_cost_chunk_512(const double* X, const double* U, const double* W, double wmax, int m,
                            const double* o, CostChunk& c, int* suspect) {
  return W ? fill_cost_chunk_lanes<true>(X, U, W, wmax, m, o, c, suspect)
           : fill_cost_chunk_lanes<false>(X, U, nullptr, 1.0, m, o, c, suspect);
}
#endif
#undef SOSPNP_FILL_BODY
int fill_cost_chunk(const double* X, const double* U, const double* W, double wmax, int m, const double* o,
                    CostChunk& c, int* suspect) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return fill_cost_chunk_512(X, U, W, wmax, m, o, c, suspect);
  if (level >= 1) return fill_cost_chunk_256(X, U, W, wmax, m, o, c, suspect);
#endif
  return fill_cost_chunk_base(X, U, W, wmax, m, o, c, suspect);
}

// The chunk of kChunk lines (L: their two points a line, packed, 6 kChunk readable; N: their
// normals, packed; W null: unit weights; weights divided here by wmax), shifted by o, as rows
// of the points' sums: a line's two points share alpha = w n n^T / |n|^2, so one row holds both,
// alpha and w doubled and beta the mean of the two points' beta (the sums' beta_9 = 1 then counts
// two points; *2 and /2 are exact). Lines k >= m and zero-weight lines get alpha = w = beta = 0.
// Returns the number of lines in use whose |n|^2 leaves [kNormLo, kNormHi] (their alpha is left
// for the caller to redo).
template <bool Weighted>
SOSPNP_INLINE int fill_line_chunk_impl(const double* __restrict L, const double* __restrict N,
                                       const double* __restrict W, double wmax, int m, const double* o,
                                       CostChunk& __restrict c) {
  int odd = 0;
  const double o0 = o[0], o1 = o[1], o2 = o[2];
  for (int k = 0; k < kChunk; ++k) {
    const double wk = Weighted ? W[k] / wmax : 1.0 / wmax;  // unit weights: 1 / wmax each
    const bool use = (k < m) & (wk > 0);
    const double* P = L + 6 * k;
    const double ax = use ? P[0] - o0 : 0.0, ay = use ? P[1] - o1 : 0.0, az = use ? P[2] - o2 : 0.0;
    const double bx = use ? P[3] - o0 : 0.0, by = use ? P[4] - o1 : 0.0, bz = use ? P[5] - o2 : 0.0;
    const double nx = use ? N[3 * k] : 1.0, ny = use ? N[3 * k + 1] : 0.0, nz = use ? N[3 * k + 2] : 0.0;
    const double nn = nx * nx + ny * ny + nz * nz;
    const double s = use ? 2.0 * wk / nn : 0.0;
    odd += use & !((nn >= kNormLo) & (nn <= kNormHi));
    c.alpha[0][k] = s * (nx * nx);
    c.alpha[1][k] = s * (nx * ny);
    c.alpha[2][k] = s * (nx * nz);
    c.alpha[3][k] = s * (ny * ny);
    c.alpha[4][k] = s * (ny * nz);
    c.alpha[5][k] = s * (nz * nz);
    c.w[k] = use ? 2.0 * wk : 0.0;
    c.beta[0][k] = 0.5 * (ax * ax + bx * bx);
    c.beta[1][k] = 0.5 * (ax * ay + bx * by);
    c.beta[2][k] = 0.5 * (ax * az + bx * bz);
    c.beta[3][k] = 0.5 * (ay * ay + by * by);
    c.beta[4][k] = 0.5 * (ay * az + by * bz);
    c.beta[5][k] = 0.5 * (az * az + bz * bz);
    c.beta[6][k] = 0.5 * (ax + bx);
    c.beta[7][k] = 0.5 * (ay + by);
    c.beta[8][k] = 0.5 * (az + bz);
  }
  return odd;
}
int fill_line_chunk_base(const double* L, const double* N, const double* W, double wmax, int m,
                         const double* o, CostChunk& c) {
  return W ? fill_line_chunk_impl<true>(L, N, W, wmax, m, o, c)
           : fill_line_chunk_impl<false>(L, N, nullptr, wmax, m, o, c);
}
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T256 int fill_line_chunk_256(const double* L, const double* N, const double* W, double wmax, int m,
                                    const double* o, CostChunk& c) {
  return W ? fill_line_chunk_impl<true>(L, N, W, wmax, m, o, c)
           : fill_line_chunk_impl<false>(L, N, nullptr, wmax, m, o, c);
}
SOSPNP_T512 int fill_line_chunk_512(const double* L, const double* N, const double* W, double wmax, int m,
                                    const double* o, CostChunk& c) {
  return W ? fill_line_chunk_impl<true>(L, N, W, wmax, m, o, c)
           : fill_line_chunk_impl<false>(L, N, nullptr, wmax, m, o, c);
}
#endif
int fill_line_chunk(const double* L, const double* N, const double* W, double wmax, int m, const double* o,
                    CostChunk& c) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return fill_line_chunk_512(L, N, W, wmax, m, o, c);
  if (level >= 1) return fill_line_chunk_256(L, N, W, wmax, m, o, c);
#endif
  return fill_line_chunk_base(L, N, W, wmax, m, o, c);
}

template <bool Weighted, class V>
SOSPNP_INLINE void accumulate_cost_chunk_impl(const CostChunk& __restrict c, CostSums& __restrict acc) {
  constexpr int kW = static_cast<int>(sizeof(V) / sizeof(double));
  for (int h = 0; h < kLanes; h += kW) {
    for (int j = 0; j < 9; ++j) {
      V s0 = loadv<V>(acc[0][j] + h), s1 = loadv<V>(acc[1][j] + h), s2 = loadv<V>(acc[2][j] + h),
        s3 = loadv<V>(acc[3][j] + h), s4 = loadv<V>(acc[4][j] + h), s5 = loadv<V>(acc[5][j] + h),
        s6 = loadv<V>(acc[6][j] + h);
      for (int k = h; k < kChunk; k += kLanes) {
        const V b = loadv<V>(c.beta[j] + k);
        s0 += loadv<V>(c.alpha[0] + k) * b;
        s1 += loadv<V>(c.alpha[1] + k) * b;
        s2 += loadv<V>(c.alpha[2] + k) * b;
        s3 += loadv<V>(c.alpha[3] + k) * b;
        s4 += loadv<V>(c.alpha[4] + k) * b;
        s5 += loadv<V>(c.alpha[5] + k) * b;
        if (Weighted)
          s6 += loadv<V>(c.w + k) * b;
        else
          s6 += b;
      }
      storev(acc[0][j] + h, s0), storev(acc[1][j] + h, s1), storev(acc[2][j] + h, s2);
      storev(acc[3][j] + h, s3), storev(acc[4][j] + h, s4), storev(acc[5][j] + h, s5);
      storev(acc[6][j] + h, s6);
    }
    // j = 9 (beta_9 = 1): the sums of alpha and w.
    V s0 = loadv<V>(acc[0][9] + h), s1 = loadv<V>(acc[1][9] + h), s2 = loadv<V>(acc[2][9] + h),
      s3 = loadv<V>(acc[3][9] + h), s4 = loadv<V>(acc[4][9] + h), s5 = loadv<V>(acc[5][9] + h),
      s6 = loadv<V>(acc[6][9] + h);
    for (int k = h; k < kChunk; k += kLanes) {
      s0 += loadv<V>(c.alpha[0] + k);
      s1 += loadv<V>(c.alpha[1] + k);
      s2 += loadv<V>(c.alpha[2] + k);
      s3 += loadv<V>(c.alpha[3] + k);
      s4 += loadv<V>(c.alpha[4] + k);
      s5 += loadv<V>(c.alpha[5] + k);
      s6 += loadv<V>(c.w + k);
    }
    storev(acc[0][9] + h, s0), storev(acc[1][9] + h, s1), storev(acc[2][9] + h, s2);
    storev(acc[3][9] + h, s3), storev(acc[4][9] + h, s4), storev(acc[5][9] + h, s5);
    storev(acc[6][9] + h, s6);
  }
}

// AVX-512: the sums of NJ rows j0.. of beta at once (7 x NJ accumulators in registers; each
// alpha loaded once per NJ rows). Per lane the same products in the same order as
// accumulate_cost_chunk_impl.
template <bool Weighted, int J0, int NJ>
SOSPNP_INLINE void accumulate_block(const CostChunk& __restrict c, CostSums& __restrict acc) {
  Lanes s[7][NJ];
  for (int a = 0; a < 7; ++a)
    for (int jj = 0; jj < NJ; ++jj) s[a][jj] = load(acc[a][J0 + jj]);
  for (int k = 0; k < kChunk; k += kLanes) {
    Lanes al[7];
    for (int a = 0; a < 6; ++a) al[a] = load(c.alpha[a] + k);
    al[6] = load(c.w + k);
    for (int jj = 0; jj < NJ; ++jj) {
      const Lanes b = load(c.beta[J0 + jj] + k);
      for (int a = 0; a < 6; ++a) s[a][jj] += al[a] * b;
      if (Weighted)
        s[6][jj] += al[6] * b;
      else
        s[6][jj] += b;
    }
  }
  for (int a = 0; a < 7; ++a)
    for (int jj = 0; jj < NJ; ++jj) store(acc[a][J0 + jj], s[a][jj]);
}

template <bool Weighted>
SOSPNP_INLINE void accumulate_cost_chunk_blocked(const CostChunk& __restrict c, CostSums& __restrict acc) {
  accumulate_block<Weighted, 0, 3>(c, acc);
  accumulate_block<Weighted, 3, 3>(c, acc);
  accumulate_block<Weighted, 6, 3>(c, acc);
  // j = 9 (beta_9 = 1): the sums of alpha and w.
  Lanes s[7];
  for (int a = 0; a < 7; ++a) s[a] = load(acc[a][9]);
  for (int k = 0; k < kChunk; k += kLanes) {
    for (int a = 0; a < 6; ++a) s[a] += load(c.alpha[a] + k);
    s[6] += load(c.w + k);
  }
  for (int a = 0; a < 7; ++a) store(acc[a][9], s[a]);
}

// acc += the chunk's sums (CostSums). weighted false: every w is 0 or 1 and beta = 0 where w = 0,
// so w beta_j = beta_j exactly: row 6 is summed without the products. All 8 lanes at once where
// AVX-512 runs, half of them at a time elsewhere.
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T512 void accumulate_cost_chunk_512(const CostChunk& c, bool weighted, CostSums& acc) {
  if (weighted)
    accumulate_cost_chunk_blocked<true>(c, acc);
  else
    accumulate_cost_chunk_blocked<false>(c, acc);
}
SOSPNP_T256 void accumulate_cost_chunk_256(const CostChunk& c, bool weighted, CostSums& acc) {
  if (weighted)
    accumulate_cost_chunk_impl<true, HalfLanes>(c, acc);
  else
    accumulate_cost_chunk_impl<false, HalfLanes>(c, acc);
}
#endif
void accumulate_cost_chunk_base(const CostChunk& c, bool weighted, CostSums& acc) {
  if (weighted)
    accumulate_cost_chunk_impl<true, HalfLanes>(c, acc);
  else
    accumulate_cost_chunk_impl<false, HalfLanes>(c, acc);
}
void accumulate_cost_chunk(const CostChunk& c, bool weighted, CostSums& acc) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return accumulate_cost_chunk_512(c, weighted, acc);
  if (level >= 1) return accumulate_cost_chunk_256(c, weighted, acc);
#endif
  accumulate_cost_chunk_base(c, weighted, acc);
}

// The rig's sums of one chunk (RayOrigins), after its alpha, w and beta are final (bearings of
// extreme length redone): with c = O - ref masked to 0 where w = 0 and w e = w c - alpha c
// (alpha = w u u^T, so w e = w Q c):  acc[0..3) += w e, acc[3..12) += w e p^T (row-major),
// acc[12] += c^T w e, acc[13] += (c - c) (0 iff every origin coordinate is finite; O is zero
// past the chunk's points), over the blocks k < nk (nk a multiple of kLanes: past the points
// every term is 0). Lane l takes the points k = l mod kLanes, in kW-lane sweeps as
// accumulate_cost_chunk_impl: the same operations on the same points in every copy.
using RaySums = double[14][kLanes];

template <class V>
SOSPNP_INLINE void accumulate_rays_impl(const CostChunk& __restrict c, const double* __restrict O,
                                        const double* ref, int nk, RaySums& __restrict acc) {
  using I = typename lanes::Traits<V>::I;
  constexpr int kW = static_cast<int>(sizeof(V) / sizeof(double));
  const V r0 = V{} + ref[0], r1 = V{} + ref[1], r2 = V{} + ref[2];
  for (int h = 0; h < kLanes; h += kW) {
    V s[14];
    for (int j = 0; j < 14; ++j) s[j] = loadv<V>(acc[j] + h);
    for (int k = h; k < nk; k += kLanes) {
      V o0, o1, o2;
      lanes::deinterleave(O + 3 * k, o0, o1, o2);
      s[13] += ((o0 - o0) + (o1 - o1)) + (o2 - o2);
      const V w = loadv<V>(c.w + k);
      const I use = w > 0.0;
      const V c0 = lanes::keep(o0 - r0, use), c1 = lanes::keep(o1 - r1, use), c2 = lanes::keep(o2 - r2, use);
      const V a00 = loadv<V>(c.alpha[0] + k), a01 = loadv<V>(c.alpha[1] + k), a02 = loadv<V>(c.alpha[2] + k),
              a11 = loadv<V>(c.alpha[3] + k), a12 = loadv<V>(c.alpha[4] + k), a22 = loadv<V>(c.alpha[5] + k);
      const V e0 = w * c0 - ((a00 * c0 + a01 * c1) + a02 * c2);
      const V e1 = w * c1 - ((a01 * c0 + a11 * c1) + a12 * c2);
      const V e2 = w * c2 - ((a02 * c0 + a12 * c1) + a22 * c2);
      const V p0 = loadv<V>(c.beta[6] + k), p1 = loadv<V>(c.beta[7] + k), p2 = loadv<V>(c.beta[8] + k);
      s[0] += e0;
      s[1] += e1;
      s[2] += e2;
      s[3] += e0 * p0;
      s[4] += e0 * p1;
      s[5] += e0 * p2;
      s[6] += e1 * p0;
      s[7] += e1 * p1;
      s[8] += e1 * p2;
      s[9] += e2 * p0;
      s[10] += e2 * p1;
      s[11] += e2 * p2;
      s[12] += (c0 * e0 + c1 * e1) + c2 * e2;
    }
    for (int j = 0; j < 14; ++j) storev(acc[j] + h, s[j]);
  }
}
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T512 void accumulate_rays_512(const CostChunk& c, const double* O, const double* ref, int nk,
                                     RaySums& acc) {
  accumulate_rays_impl<Lanes>(c, O, ref, nk, acc);
}
SOSPNP_T256 void accumulate_rays_256(const CostChunk& c, const double* O, const double* ref, int nk,
                                     RaySums& acc) {
  accumulate_rays_impl<HalfLanes>(c, O, ref, nk, acc);
}
#endif
void accumulate_rays_base(const CostChunk& c, const double* O, const double* ref, int nk, RaySums& acc) {
  accumulate_rays_impl<HalfLanes>(c, O, ref, nk, acc);
}
void accumulate_rays(const CostChunk& c, const double* O, const double* ref, int nk, RaySums& acc) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return accumulate_rays_512(c, O, ref, nk, acc);
  if (level >= 1) return accumulate_rays_256(c, O, ref, nk, acc);
#endif
  accumulate_rays_base(c, O, ref, nk, acc);
}

template <bool Weighted>
SOSPNP_INLINE int eq1_kernel_impl(const double* __restrict X, const double* __restrict U,
                                  const double* __restrict W, int n, const double* R, const double* o,
                                  const double* ts, double* e, int* count) {
  Lanes es = {};
  int cnt = 0, odd = 0;
  const double R0 = R[0], R1 = R[1], R2 = R[2], R3 = R[3], R4 = R[4], R5 = R[5], R6 = R[6], R7 = R[7],
               R8 = R[8];
  const double o0 = o[0], o1 = o[1], o2 = o[2], t0 = ts[0], t1 = ts[1], t2 = ts[2];
  alignas(64) double v[kChunk];  // the chunk's terms, then summed in kLanes lanes
  for (int i0 = 0; i0 < n; i0 += kChunk) {
    const int m = std::min(kChunk, n - i0);  // a multiple of kLanes
    const double* Xc = X + 3 * i0;
    const double* Uc = U + 3 * i0;
    for (int k = 0; k < m; ++k) {
      const double px = Xc[3 * k] - o0, py = Xc[3 * k + 1] - o1, pz = Xc[3 * k + 2] - o2;
      const double bx = Uc[3 * k], by = Uc[3 * k + 1], bz = Uc[3 * k + 2];
      const double x0 = ((R0 * px + R3 * py) + R6 * pz) + t0;
      const double x1 = ((R1 * px + R4 * py) + R7 * pz) + t1;
      const double x2 = ((R2 * px + R5 * py) + R8 * pz) + t2;
      const double bb = bx * bx + by * by + bz * bz;
      const double d = bx * x0 + by * x1 + bz * x2;
      const double f = d / bb;
      const double r0 = x0 - bx * f, r1 = x1 - by * f, r2 = x2 - bz * f;
      const double rr = r0 * r0 + r1 * r1 + r2 * r2;
      const bool normal = (bb >= kNormLo) & (bb <= kNormHi);
      if (Weighted) {
        const double w = W[i0 + k];
        v[k] = (normal & (w > 0)) ? w * rr : 0.0;
      } else {
        v[k] = normal ? rr : 0.0;
      }
      cnt += normal & (d > 0);
      odd += !normal;
    }
    for (int k = 0; k < m; k += kLanes) es += load(v + k);
  }
  store(e, es);
  *count = cnt;
  return odd;
}

// Eq. (1) over points [0, n) with n a multiple of kLanes (packed columns as fill_cost_chunk; W
// null: unit weights, zero-weight points add nothing; R column-major): x = R (p - o) + ts, the
// residual x - b (b^T x) / |b|^2, kLanes partial sums e[l] (lane l: points i = l mod kLanes).
// Counts b^T x > 0 into *count. Points whose |b|^2 leaves [kNormLo, kNormHi] are left out of both
// and counted in the return value.
#define SOSPNP_EQ1_BODY                                            \
  return W ? eq1_kernel_impl<true>(X, U, W, n, R, o, ts, e, count) \
           : eq1_kernel_impl<false>(X, U, nullptr, n, R, o, ts, e, count);
int eq1_kernel_base(const double* X, const double* U, const double* W, int n, const double* R,
                    const double* o, const double* ts, double* e, int* count){SOSPNP_EQ1_BODY}
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T256
    int eq1_kernel_256(const double* X, const double* U, const double* W, int n, const double* R,
                       const double* o, const double* ts, double* e, int* count){SOSPNP_EQ1_BODY} SOSPNP_T512
    int eq1_kernel_512(const double* X, const double* U, const double* W, int n, const double* R,
                       const double* o, const double* ts, double* e, int* count) {
  SOSPNP_EQ1_BODY
}
#endif
#undef SOSPNP_EQ1_BODY
int eq1_kernel(const double* X, const double* U, const double* W, int n, const double* R, const double* o,
               const double* ts, double* e, int* count) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return eq1_kernel_512(X, U, W, n, R, o, ts, e, count);
  if (level >= 1) return eq1_kernel_256(X, U, W, n, R, o, ts, e, count);
#endif
  return eq1_kernel_base(X, U, W, n, R, o, ts, e, count);
}

// The lines' share of E over lines [0, m) with m a multiple of kLanes (lines3d packed, two points
// a line; normals packed; V null: unit weights): x = R (P - o) + ts, per line
// v ((n^T x_1)^2 + (n^T x_2)^2) / |n|^2, kLanes partial sums e[l] (lane l: the lines j = l mod
// kLanes). Counts the points with x_z > 0 into *count. Lines whose |n|^2 leaves [kNormLo, kNormHi]
// are left out of the sums (not of the count) and counted in the return value.
template <bool Weighted>
SOSPNP_INLINE int line_eq1_kernel_impl(const double* __restrict L, const double* __restrict N,
                                       const double* __restrict V, int m, const double* R, const double* o,
                                       const double* ts, double* e, int* count) {
  Lanes es = {};
  int cnt = 0, odd = 0;
  const double R0 = R[0], R1 = R[1], R2 = R[2], R3 = R[3], R4 = R[4], R5 = R[5], R6 = R[6], R7 = R[7],
               R8 = R[8];
  const double o0 = o[0], o1 = o[1], o2 = o[2], t0 = ts[0], t1 = ts[1], t2 = ts[2];
  alignas(64) double v[kChunk];  // the chunk's terms (one per line), then summed in kLanes lanes
  for (int j0 = 0; j0 < m; j0 += kChunk) {
    const int mm = std::min(kChunk, m - j0);  // a multiple of kLanes
    const double* Lc = L + 6 * j0;
    const double* Nc = N + 3 * j0;
    for (int k = 0; k < mm; ++k) {
      const double nx = Nc[3 * k], ny = Nc[3 * k + 1], nz = Nc[3 * k + 2];
      const double nn = (nx * nx + ny * ny) + nz * nz;
      const bool normal = (nn >= kNormLo) & (nn <= kNormHi);
      const double w = Weighted ? V[j0 + k] : 1.0;
      const bool use = Weighted ? normal & (w > 0) : normal;
      const double* A = Lc + 6 * k;
      const double ax = A[0] - o0, ay = A[1] - o1, az = A[2] - o2;
      const double bx = A[3] - o0, by = A[4] - o1, bz = A[5] - o2;
      const double xa0 = ((R0 * ax + R3 * ay) + R6 * az) + t0, xb0 = ((R0 * bx + R3 * by) + R6 * bz) + t0;
      const double xa1 = ((R1 * ax + R4 * ay) + R7 * az) + t1, xb1 = ((R1 * bx + R4 * by) + R7 * bz) + t1;
      const double xa2 = ((R2 * ax + R5 * ay) + R8 * az) + t2, xb2 = ((R2 * bx + R5 * by) + R8 * bz) + t2;
      const double da = (nx * xa0 + ny * xa1) + nz * xa2, db = (nx * xb0 + ny * xb1) + nz * xb2;
      const double s = w / nn;
      v[k] = use ? s * (da * da) + s * (db * db) : 0.0;
      cnt += (xa2 > 0) + (xb2 > 0);
      odd += !normal;
    }
    for (int k = 0; k < mm; k += kLanes) es += load(v + k);
  }
  store(e, es);
  *count = cnt;
  return odd;
}

#ifdef SOSPNP_COST_DISPATCH
// line_eq1_kernel_impl on 8 lines at a time in AVX-512 registers: the same formulas and lanes.
template <bool Weighted>
SOSPNP_INLINE512 int line_eq1_kernel_lanes(const double* __restrict L, const double* __restrict N,
                                           const double* __restrict V, int m, const double* R,
                                           const double* o, const double* ts, double* e, int* count) {
  const __m512d R0 = _mm512_set1_pd(R[0]), R1 = _mm512_set1_pd(R[1]), R2 = _mm512_set1_pd(R[2]),
                R3 = _mm512_set1_pd(R[3]), R4 = _mm512_set1_pd(R[4]), R5 = _mm512_set1_pd(R[5]),
                R6 = _mm512_set1_pd(R[6]), R7 = _mm512_set1_pd(R[7]), R8 = _mm512_set1_pd(R[8]);
  const __m512d o0 = _mm512_set1_pd(o[0]), o1 = _mm512_set1_pd(o[1]), o2 = _mm512_set1_pd(o[2]);
  const __m512d t0 = _mm512_set1_pd(ts[0]), t1 = _mm512_set1_pd(ts[1]), t2 = _mm512_set1_pd(ts[2]);
  const __m512d zero = _mm512_setzero_pd(), lo = _mm512_set1_pd(kNormLo), hi = _mm512_set1_pd(kNormHi);
  const __m512i even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14),
                oddl = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
  __m512d es = zero;
  int cnt = 0, odd = 0;
  for (int j = 0; j < m; j += 8) {
    __m512d nx, ny, nz, x0, y0, z0, x1, y1, z1;
    lanes::deinterleave512(N + 3 * j, nx, ny, nz);
    lanes::deinterleave512(L + 6 * j, x0, y0, z0);       // the points a0 b0 a1 b1 .. a3 b3
    lanes::deinterleave512(L + 6 * j + 24, x1, y1, z1);  // a4 b4 .. a7 b7
    const __m512d ax = _mm512_permutex2var_pd(x0, even, x1) - o0,
                  bx = _mm512_permutex2var_pd(x0, oddl, x1) - o0;
    const __m512d ay = _mm512_permutex2var_pd(y0, even, y1) - o1,
                  by = _mm512_permutex2var_pd(y0, oddl, y1) - o1;
    const __m512d az = _mm512_permutex2var_pd(z0, even, z1) - o2,
                  bz = _mm512_permutex2var_pd(z0, oddl, z1) - o2;
    const __m512d nn = (nx * nx + ny * ny) + nz * nz;
    const __mmask8 normal = _mm512_cmp_pd_mask(nn, lo, _CMP_GE_OQ) & _mm512_cmp_pd_mask(nn, hi, _CMP_LE_OQ);
    const __m512d w = Weighted ? _mm512_loadu_pd(V + j) : _mm512_set1_pd(1.0);
    const __mmask8 use = Weighted ? normal & _mm512_cmp_pd_mask(w, zero, _CMP_GT_OQ) : normal;
    const __m512d xa0 = ((R0 * ax + R3 * ay) + R6 * az) + t0, xb0 = ((R0 * bx + R3 * by) + R6 * bz) + t0;
    const __m512d xa1 = ((R1 * ax + R4 * ay) + R7 * az) + t1, xb1 = ((R1 * bx + R4 * by) + R7 * bz) + t1;
    const __m512d xa2 = ((R2 * ax + R5 * ay) + R8 * az) + t2, xb2 = ((R2 * bx + R5 * by) + R8 * bz) + t2;
    const __m512d da = (nx * xa0 + ny * xa1) + nz * xa2, db = (nx * xb0 + ny * xb1) + nz * xb2;
    const __m512d s = w / nn;
    // the term where the line is used (masked: never 0 times an overflow)
    es = _mm512_mask_add_pd(es, use, es, s * (da * da) + s * (db * db));
    cnt += __builtin_popcount(_mm512_cmp_pd_mask(xa2, zero, _CMP_GT_OQ)) +
           __builtin_popcount(_mm512_cmp_pd_mask(xb2, zero, _CMP_GT_OQ));
    odd += __builtin_popcount(~normal & 0xFF);
  }
  _mm512_storeu_pd(e, es);
  *count = cnt;
  return odd;
}
#endif

int line_eq1_kernel_base(const double* L, const double* N, const double* V, int m, const double* R,
                         const double* o, const double* ts, double* e, int* count) {
  return V ? line_eq1_kernel_impl<true>(L, N, V, m, R, o, ts, e, count)
           : line_eq1_kernel_impl<false>(L, N, nullptr, m, R, o, ts, e, count);
}
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T256 int line_eq1_kernel_256(const double* L, const double* N, const double* V, int m, const double* R,
                                    const double* o, const double* ts, double* e, int* count) {
  return V ? line_eq1_kernel_impl<true>(L, N, V, m, R, o, ts, e, count)
           : line_eq1_kernel_impl<false>(L, N, nullptr, m, R, o, ts, e, count);
}
SOSPNP_T512 int line_eq1_kernel_512(const double* L, const double* N, const double* V, int m, const double* R,
                                    const double* o, const double* ts, double* e, int* count) {
  return V ? line_eq1_kernel_lanes<true>(L, N, V, m, R, o, ts, e, count)
           : line_eq1_kernel_lanes<false>(L, N, nullptr, m, R, o, ts, e, count);
}
#endif
int line_eq1_kernel(const double* L, const double* N, const double* V, int m, const double* R,
                    const double* o, const double* ts, double* e, int* count) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return line_eq1_kernel_512(L, N, V, m, R, o, ts, e, count);
  if (level >= 1) return line_eq1_kernel_256(L, N, V, m, R, o, ts, e, count);
#endif
  return line_eq1_kernel_base(L, N, V, m, R, o, ts, e, count);
}

// Whether the n values from p are all finite: x - x is 0 exactly iff x is finite, so a sum of
// them is 0 iff all are (an infinity or a NaN makes it NaN).
SOSPNP_INLINE bool values_finite_impl(const double* __restrict p, long n) {
  Lanes f0 = {}, f1 = {};
  long i = 0;
  for (; i + 2 * kLanes <= n; i += 2 * kLanes) {
    const Lanes a = load(p + i), b = load(p + i + kLanes);
    f0 += a - a;
    f1 += b - b;
  }
  alignas(64) double c[kLanes];
  store(c, f0 + f1);
  double s = lane_sum(c);
  for (; i < n; ++i) s += p[i] - p[i];
  return s == 0;
}
// Whether each of the n packed columns from p has a nonzero entry, and whether no two consecutive
// columns (2j, 2j + 1) of the 2m from p are equal: plain loops, and 8 columns at a time in AVX-512.
bool columns_nonzero_base(const double* p, long n) {
  bool zero = false;
  for (long j = 0; j < n; ++j) zero |= (p[3 * j] == 0) & (p[3 * j + 1] == 0) & (p[3 * j + 2] == 0);
  return !zero;
}
bool pairs_distinct_base(const double* p, long m) {
  bool equal = false;
  for (long j = 0; j < m; ++j) {
    const double* a = p + 6 * j;
    equal |= (a[0] == a[3]) & (a[1] == a[4]) & (a[2] == a[5]);
  }
  return !equal;
}
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T512 bool columns_nonzero_512(const double* p, long n) {
  const __m512d zero = _mm512_setzero_pd();
  __mmask8 any = 0;
  long j = 0;
  for (; j + 8 <= n; j += 8) {
    __m512d x, y, z;
    lanes::deinterleave512(p + 3 * j, x, y, z);
    any |= _mm512_cmp_pd_mask(x, zero, _CMP_EQ_OQ) & _mm512_cmp_pd_mask(y, zero, _CMP_EQ_OQ) &
           _mm512_cmp_pd_mask(z, zero, _CMP_EQ_OQ);
  }
  return any == 0 && columns_nonzero_base(p + 3 * j, n - j);
}
SOSPNP_T512 bool pairs_distinct_512(const double* p, long m) {
  const __m512i even = _mm512_setr_epi64(0, 2, 4, 6, 8, 10, 12, 14),
                odd = _mm512_setr_epi64(1, 3, 5, 7, 9, 11, 13, 15);
  __mmask8 any = 0;
  long j = 0;
  for (; j + 8 <= m; j += 8) {
    __m512d x0, y0, z0, x1, y1, z1;
    lanes::deinterleave512(p + 6 * j, x0, y0, z0);
    lanes::deinterleave512(p + 6 * j + 24, x1, y1, z1);
    const __mmask8 ex = _mm512_cmp_pd_mask(_mm512_permutex2var_pd(x0, even, x1),
                                           _mm512_permutex2var_pd(x0, odd, x1), _CMP_EQ_OQ);
    const __mmask8 ey = _mm512_cmp_pd_mask(_mm512_permutex2var_pd(y0, even, y1),
                                           _mm512_permutex2var_pd(y0, odd, y1), _CMP_EQ_OQ);
    const __mmask8 ez = _mm512_cmp_pd_mask(_mm512_permutex2var_pd(z0, even, z1),
                                           _mm512_permutex2var_pd(z0, odd, z1), _CMP_EQ_OQ);
    any |= ex & ey & ez;
  }
  return any == 0 && pairs_distinct_base(p + 6 * j, m - j);
}
#endif
bool values_finite_base(const double* p, long n) { return values_finite_impl(p, n); }
#ifdef SOSPNP_COST_DISPATCH
SOSPNP_T256 bool values_finite_256(const double* p, long n) { return values_finite_impl(p, n); }
SOSPNP_T512 bool values_finite_512(const double* p, long n) { return values_finite_impl(p, n); }
#endif

#undef SOSPNP_INLINE
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#pragma GCC pop_options
#endif
}  // namespace kernels

Eigen::Vector4d linear_rotation_estimate(const Cost& cost) {
  using Mat9 = Eigen::Matrix<double, 9, 9>;
  const Mat9 Ps = cost.P + (1e-12 * cost.P.trace()) * Mat9::Identity();
  const Eigen::LLT<Mat9> llt(Ps);
  if (llt.info() != Eigen::Success) return Eigen::Vector4d(1, 0, 0, 0);
  // Pinv = L^-T L^-1 with L^-1 by forward substitution (plain loops: Eigen's blocked triangular
  // solve and GEMM cost more than the arithmetic at this size).
  const Mat9 Lf = llt.matrixL();
  Mat9 Li = Mat9::Zero();
  for (int j = 0; j < 9; ++j) {
    Li(j, j) = 1.0 / Lf(j, j);
    for (int i = j + 1; i < 9; ++i) {
      double acc = 0;
      for (int k = j; k < i; ++k) acc += Lf(i, k) * Li(k, j);
      Li(i, j) = -acc / Lf(i, i);
    }
  }
  const Mat9 Pinv = Li.transpose().lazyProduct(Li);
  int j = 0;
  Pinv.diagonal().maxCoeff(&j);
  Eigen::Matrix<double, 9, 1> r = Pinv.col(j);
  for (int it = 0; it < 3; ++it) r = (Pinv * r).normalized();
  Eigen::Matrix3d M;
  M << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  if (M.determinant() < 0) M = -M;
  // Nearest rotation to M: its polar factor, by the scaled Newton iteration M <- (g M + M^-T / g) / 2.
  Eigen::Matrix3d R = M;
  for (int it = 0; it < 8; ++it) {
    const double d = R.determinant();
    if (!(std::abs(d) > 1e-300) || !std::isfinite(d)) return Eigen::Vector4d(1, 0, 0, 0);
    const double g = std::pow(std::abs(d), -1.0 / 3.0);
    const Eigen::Matrix3d Rn = 0.5 * (g * R + R.inverse().transpose() / g);
    const double change = (Rn - R).cwiseAbs().maxCoeff();
    R = Rn;
    if (change < 1e-6) break;
  }
  return rotation_to_quaternion(R);
}

Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights) {
  return build_cost(points, bearings, weights, nullptr);
}

namespace {
static constexpr int kSym[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
static constexpr int kIdx[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};

// Bearings of extreme length (|b|^2 would overflow or underflow) in a chunk: u by unit().
void fix_extreme_bearings(const Eigen::Ref<const Eigen::Matrix3Xd>& bearings, int i0, int m,
                          CostChunk& chunk) {
  for (int k = 0; k < m; ++k) {
    if (!(chunk.w[k] > 0)) continue;
    const Eigen::Vector3d b = bearings.col(i0 + k);
    const double bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];  // as the kernel
    if (bb >= kNormLo && bb <= kNormHi) continue;
    const Eigen::Vector3d u = unit(b);
    for (int a = 0; a < 6; ++a) chunk.alpha[a][k] = chunk.w[k] * u[kSym[a][0]] * u[kSym[a][1]];
  }
}

// The rig's sums on the chunk's final alpha, w and beta (Oc: the origins' copy, zero past the
// chunk's points).
void add_chunk_rays(RayOrigins& rays, const CostChunk& chunk, int i0, int m,
                    Eigen::Matrix<double, 3, kChunk>& Oc, kernels::RaySums& racc) {
  // The chunk's blocks of kLanes with points in them (past them every term is 0).
  const int nk = (m + kLanes - 1) / kLanes * kLanes;
  const double* O = rays.data + rays.stride * i0;
  if (rays.stride != 3 || m < kChunk) {
    for (int k = 0; k < nk; ++k)
      for (int a = 0; a < 3; ++a) Oc(a, k) = k < m ? O[rays.stride * k + a] : 0.0;
    O = Oc.data();
  }
  kernels::accumulate_rays(chunk, O, rays.ref, nk, racc);
}

// The pass over the points: M = sum alpha beta^T (below), weights w' = w / wmax, points shifted
// by origin; clears cost.values_checked where it saw a bad value.
Eigen::Matrix<double, 7, 10> point_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                           const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                           const Eigen::Ref<const Eigen::VectorXd>& weights, double wmax,
                                           const Eigen::Vector3d& origin, RayOrigins* rays, Cost& cost) {
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  // With Q = I - u u^T and z = u (x) p:  sum w Q = (sum w) I - sum w u u^T,
  // (sum w Q C)_{a, 3c+k} = [a == c] (sum w p)_k - sum w u_a u_c p_k,
  // sum w Q (x) p p^T = I (x) (sum w p p^T) - sum w (u u^T) (x) (p p^T).
  // All of these are entries of M = sum alpha beta^T with alpha = w (sym(u u^T), 1) and
  // beta = (sym(p p^T), p, 1) (sym: the 6 distinct entries; w u u^T = w b b^T / |b|^2 for the
  // bearing b as given): a third of the flops of forming the 9 x 9 and 3 x 9 sums directly. One
  // pass over the points, in chunks: alpha and beta of kChunk points into a structure-of-arrays
  // scratch (on the stack), then the 70 sums over it, kLanes partial sums each (vectorised).
  Eigen::Matrix<double, 7, 10> M;
  alignas(64) CostSums acc = {};
  CostChunk chunk;
  // The chunks the kernel cannot read in place (columns not packed, the last partial one) are
  // copied here first; its unused columns stay readable (zero).
  Eigen::Matrix<double, 3, kChunk> Xc = Eigen::Matrix<double, 3, kChunk>::Zero();
  Eigen::Matrix<double, 3, kChunk> Uc = Eigen::Matrix<double, 3, kChunk>::Zero();
  Eigen::Matrix<double, kChunk, 1> Wc = Eigen::Matrix<double, kChunk, 1>::Zero();
  alignas(64) kernels::RaySums racc = {};
  Eigen::Matrix<double, 3, kChunk> Oc;  // origins' copy (rays): zero past the chunk's points
  const bool packed = points.outerStride() == 3 && bearings.outerStride() == 3;
  const double* w_all = weighted ? weights.data() : nullptr;
  for (int i0 = 0; i0 < n; i0 += kChunk) {
    const int m = std::min(kChunk, n - i0);
    const double* X = points.col(i0).data();
    const double* U = bearings.col(i0).data();
    const double* W = weighted ? w_all + i0 : nullptr;
    if (!packed || m < kChunk) {
      Xc.leftCols(m) = points.middleCols(i0, m);
      Uc.leftCols(m) = bearings.middleCols(i0, m);
      X = Xc.data();
      U = Uc.data();
      if (weighted) {
        Wc.head(m) = weights.segment(i0, m);
        W = Wc.data();
      }
    }
    int suspect = 0;
    const int odd = kernels::fill_cost_chunk(X, U, W, wmax, m, origin.data(), chunk, &suspect);
    if (suspect > 0) cost.values_checked = false;
    if (odd > 0) fix_extreme_bearings(bearings, i0, m, chunk);
    kernels::accumulate_cost_chunk(chunk, weighted, acc);
    if (rays) add_chunk_rays(*rays, chunk, i0, m, Oc, racc);
  }
  for (int a = 0; a < 7; ++a)
    for (int j = 0; j < 10; ++j) M(a, j) = lane_sum(acc[a][j]);
  if (rays) {
    for (int a = 0; a < 6; ++a) rays->sums[a] = M(a, 9);
    rays->sums[6] = M(6, 9);
    for (int j = 0; j < 13; ++j) rays->sums[7 + j] = lane_sum(racc[j]);
    rays->finite = lane_sum(racc[13]) == 0;
  }
  return M;
}

// The sums of the translation block, the cross terms and the 9 x 9 block, and the scatter's
// moments, from the points' M and the rank-one blocks (null: none; added only when given, so
// that build_cost's values are the same bits with or without this code path).
struct BlockSums {
  Eigen::Matrix3d Qs, sum_pp;
  Eigen::Matrix<double, 3, 9> QC;
  Eigen::Matrix<double, 9, 9> CQC;
  Eigen::Vector3d sum_p;
  double sum_w = 0;
};
BlockSums block_sums(const Eigen::Matrix<double, 7, 10>& M, const RankOneMoments* extra) {
  BlockSums b;
  b.sum_w = M(6, 9);
  b.sum_p = M.block<1, 3>(6, 6).transpose();
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) {
      const int ac = kIdx[a][c];
      b.sum_pp(a, c) = M(6, ac);
      b.Qs(a, c) = (a == c ? b.sum_w : 0.0) - M(ac, 9);
      for (int k = 0; k < 3; ++k) {
        b.QC(a, 3 * c + k) = (a == c ? b.sum_p[k] : 0.0) - M(ac, 6 + k);
        for (int l = 0; l < 3; ++l)
          b.CQC(3 * a + k, 3 * c + l) = (a == c ? M(6, kIdx[k][l]) : 0.0) - M(ac, kIdx[k][l]);
      }
    }
  if (!extra) return b;
  const auto& N = extra->N;
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) {
      const int ac = kIdx[a][c];
      b.sum_pp(a, c) += extra->S(kIdx[a][c]);
      b.Qs(a, c) += N(ac, 9);
      for (int k = 0; k < 3; ++k) {
        b.QC(a, 3 * c + k) += N(ac, 6 + k);
        for (int l = 0; l < 3; ++l) b.CQC(3 * a + k, 3 * c + l) += N(ac, kIdx[k][l]);
      }
    }
  b.sum_w += extra->S(9);
  b.sum_p += extra->S.segment<3>(6).transpose();
  return b;
}

// The finish of build_cost: scale, flags, t eliminated, P normalised, the quartic.
void finish_cost(BlockSums& b, const Eigen::Vector3d& origin, double wmax, Cost& cost) {
  const Eigen::Vector3d mean = b.sum_p / b.sum_w;
  const Eigen::Matrix3d scatter = b.sum_pp / b.sum_w - mean * mean.transpose();
  const double s2 = scatter.trace();
  cost.scale = s2 > 0 ? std::sqrt(s2) : 1.0;
  cost.centroid = origin + mean;

  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es_scatter(scatter);
  const double smax = std::max(es_scatter.eigenvalues()[2], 0.0);
  cost.planar = es_scatter.eigenvalues()[0] <= 1e-6 * smax;
  cost.collinear = es_scatter.eigenvalues()[1] <= 1e-12 * smax;
  cost.plane_normal = es_scatter.eigenvectors().col(0);

  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es_q(b.Qs, Eigen::EigenvaluesOnly);
  // Nearly parallel bearings make t (and P's rounding) blow up: treat cond(sum Q) > 1e10 as
  // degenerate.
  cost.translation_determined = es_q.eigenvalues()[0] > 1e-10 * std::max(b.Qs.trace(), 1e-300);

  // Normalise: p' = p / s  =>  QC' = QC / s, CQC' = CQC / s^2.
  const double s = cost.scale;
  b.QC /= s;
  b.CQC /= s * s;
  const Eigen::Matrix3d Qs_inv = b.Qs.inverse();
  cost.A = Qs_inv * b.QC;
  cost.P = b.CQC - b.QC.transpose().lazyProduct(cost.A);
  cost.P = 0.5 * (cost.P + cost.P.transpose()).eval();
  const double tr = cost.P.trace();
  cost.trace_norm = tr > 0 ? tr : 1.0;
  cost.P /= cost.trace_norm;
  cost.trace_norm *= wmax;
  cost.origin = origin;
  const auto& L = rotation_from_quadratics();
  // Fixed-size products coefficient by coefficient (Eigen would take its blocked GEMM here).
  const Eigen::Matrix<double, 9, 10> PL = cost.P.lazyProduct(L);
  cost.quartic.G = L.transpose().lazyProduct(PL);
}
}  // namespace

Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, RayOrigins* rays) {
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  // Weights enter relative to the largest one (no overflow for any scale); the factor goes
  // into trace_norm below, so costs stay in input units.
  const double wmax = weighted ? weights.maxCoeff() : 1.0;
  // Shift by the first point: exact, and it removes any large offset before the sums.
  // (The first point that counts: a zero-weight point contributes nothing, whatever its
  // coordinates, even huge ones whose squares would overflow.)
  int first = 0;
  while (weighted && first + 1 < n && !(weights[first] > 0)) ++first;
  return build_cost(points, bearings, weights, wmax, points.col(first), nullptr, rays);
}

Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, double wmax, const Eigen::Vector3d& origin,
                const RankOneMoments* extra, RayOrigins* rays) {
  Cost cost;
  cost.n = static_cast<int>(points.cols());
  const Eigen::Matrix<double, 7, 10> M = point_moments(points, bearings, weights, wmax, origin, rays, cost);
  BlockSums b = block_sums(M, extra);
  finish_cost(b, origin, wmax, cost);
  return cost;
}

Eigen::Vector3d Cost::translation(const Eigen::Matrix3d& R) const {
  Eigen::Matrix<double, 9, 1> r;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r[3 * a + b] = R(a, b);
  const Eigen::Vector3d t_norm = -A * r;
  return scale * t_norm - R * origin;
}

double eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, int* positive_depths) {
  const Eigen::Vector3d t_shift = t + R * cost.origin;
  const int n = static_cast<int>(points.cols());
  const bool weighted = weights.size() == n;
  // Points one at a time (the tail past the last full block of kLanes, and every point when the
  // columns are not packed or a bearing has an extreme length): unit bearings.
  double tail = 0;
  int count = 0;
  auto one = [&](int i) {
    const Eigen::Vector3d x = R * (points.col(i) - cost.origin) + t_shift;
    const Eigen::Vector3d u = unit(bearings.col(i));
    const double d = u.dot(x);
    count += d > 0;
    if (weighted && !(weights[i] > 0)) return;
    const Eigen::Vector3d res = x - u * d;
    tail += (weighted ? weights[i] : 1.0) * res.squaredNorm();
  };
  int blocked = 0;
  double e[kLanes] = {};
  if (points.outerStride() == 3 && bearings.outerStride() == 3) {
    blocked = n - n % kLanes;
    const int odd = kernels::eq1_kernel(points.data(), bearings.data(), weighted ? weights.data() : nullptr,
                                        blocked, R.data(), cost.origin.data(), t_shift.data(), e, &count);
    if (odd > 0)
      for (int i = 0; i < blocked; ++i) {
        const Eigen::Vector3d b = bearings.col(i);
        const double bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];  // as the kernel
        if (!(bb >= kNormLo && bb <= kNormHi)) one(i);
      }
  }
  for (int i = blocked; i < n; ++i) one(i);
  if (positive_depths) *positive_depths = count;
  if (cost.gravity_weight > 0) return lane_sum(e) + tail + gravity_cost(cost, R);
  return lane_sum(e) + tail;
}

bool values_finite(const double* p, Eigen::Index n) {
#ifdef SOSPNP_COST_DISPATCH
  const int level = simd_level();
  if (level >= 2) return kernels::values_finite_512(p, static_cast<long>(n));
  if (level >= 1) return kernels::values_finite_256(p, static_cast<long>(n));
#endif
  return kernels::values_finite_base(p, static_cast<long>(n));
}

bool columns_nonzero(const double* p, Eigen::Index n) {
#ifdef SOSPNP_COST_DISPATCH
  if (simd_level() >= 2) return kernels::columns_nonzero_512(p, static_cast<long>(n));
#endif
  return kernels::columns_nonzero_base(p, static_cast<long>(n));
}

bool pairs_distinct(const double* p, Eigen::Index m) {
#ifdef SOSPNP_COST_DISPATCH
  if (simd_level() >= 2) return kernels::pairs_distinct_512(p, static_cast<long>(m));
#endif
  return kernels::pairs_distinct_base(p, static_cast<long>(m));
}

RankOneMoments line_point_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                  const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                                  const Eigen::Ref<const Eigen::VectorXd>& line_weights, double wmax,
                                  const Eigen::Vector3d& origin) {
  const int n = static_cast<int>(normals.cols());
  const bool weighted = line_weights.size() == n && n > 0;
  alignas(64) CostSums acc = {};
  CostChunk chunk;
  // The chunks the kernel cannot read in place (columns not packed, the last partial one) are
  // copied here first; its unused columns stay readable (zero).
  Eigen::Matrix<double, 3, 2 * kChunk> Lc = Eigen::Matrix<double, 3, 2 * kChunk>::Zero();
  Eigen::Matrix<double, 3, kChunk> Nc = Eigen::Matrix<double, 3, kChunk>::Zero();
  Eigen::Matrix<double, kChunk, 1> Wc = Eigen::Matrix<double, kChunk, 1>::Zero();
  const bool packed = lines3d.outerStride() == 3 && normals.outerStride() == 3;
  for (int j0 = 0; j0 < n; j0 += kChunk) {
    const int m = std::min(kChunk, n - j0);
    const double* L = lines3d.col(2 * j0).data();
    const double* N = normals.col(j0).data();
    const double* W = weighted ? line_weights.data() + j0 : nullptr;
    if (!packed || m < kChunk) {
      Lc.leftCols(2 * m) = lines3d.middleCols(2 * j0, 2 * m);
      Nc.leftCols(m) = normals.middleCols(j0, m);
      L = Lc.data();
      N = Nc.data();
      if (weighted) {
        Wc.head(m) = line_weights.segment(j0, m);
        W = Wc.data();
      }
    }
    const int odd = kernels::fill_line_chunk(L, N, W, wmax, m, origin.data(), chunk);
    if (odd > 0) fix_extreme_bearings(normals, j0, m, chunk);
    kernels::accumulate_cost_chunk(chunk, true, acc);  // w is 2 w': never the unweighted shortcut
  }
  RankOneMoments out;
  for (int j = 0; j < 10; ++j) {
    for (int a = 0; a < 6; ++a) out.N(a, j) = lane_sum(acc[a][j]);
    out.S(j) = lane_sum(acc[6][j]);
  }
  return out;
}

double line_point_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                       const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                       const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                       const Eigen::Ref<const Eigen::VectorXd>& line_weights, int* positive_depths) {
  const Eigen::Vector3d t_shift = t + R * cost.origin;
  const int m = static_cast<int>(normals.cols());
  const bool weighted = line_weights.size() == m;
  double tail = 0;
  int count = 0;
  // One line at a time (the tail past the last block, every line when the columns are not
  // packed, and the terms of normals of extreme length): unit normals.
  auto terms = [&](int j) {
    const double v = weighted ? line_weights[j] : 1.0;
    if (!(v > 0)) return;
    const Eigen::Vector3d nu = unit(normals.col(j));
    for (int h = 0; h < 2; ++h) {
      const double d = nu.dot(R * (lines3d.col(2 * j + h) - cost.origin) + t_shift);
      tail += v * (d * d);
    }
  };
  int blocked = 0;
  double e[kLanes] = {};
  if (lines3d.outerStride() == 3 && normals.outerStride() == 3) {
    blocked = m - m % kLanes;
    const int odd =
        kernels::line_eq1_kernel(lines3d.data(), normals.data(), weighted ? line_weights.data() : nullptr,
                                 blocked, R.data(), cost.origin.data(), t_shift.data(), e, &count);
    if (odd > 0)
      for (int j = 0; j < blocked; ++j) {
        const Eigen::Vector3d nj = normals.col(j);
        const double nn = nj[0] * nj[0] + nj[1] * nj[1] + nj[2] * nj[2];  // as the kernel
        if (!(nn >= kNormLo && nn <= kNormHi)) terms(j);
      }
  }
  for (int j = blocked; j < m; ++j) {
    terms(j);
    for (int h = 0; h < 2; ++h) count += (R * (lines3d.col(2 * j + h) - cost.origin) + t_shift)[2] > 0;
  }
  if (positive_depths) *positive_depths = count;
  return lane_sum(e) + tail;
}

Eigen::Matrix4d depth_form(const Cost& cost, const Eigen::Vector3d& point, const Eigen::Vector3d& bearing) {
  // d = u^T (C_i - A) r with C_i r = R p', p' = (X - origin) / scale; r = L v.
  const Eigen::Vector3d u = bearing / bearing.cwiseAbs().maxCoeff();
  const Eigen::Vector3d un = u.normalized();
  const Eigen::Vector3d p = (point - cost.origin) / cost.scale;
  Eigen::Matrix<double, 9, 1> m9 = -cost.A.transpose() * un;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) m9[3 * a + b] += un[a] * p[b];
  const Eigen::Matrix<double, 10, 1> m10 = rotation_from_quadratics().transpose() * m9;
  const Basis4& basis = Basis4::get();
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  for (int i = 0; i < 10; ++i) {
    const int a = basis.quad[i][0], b = basis.quad[i][1];
    if (a == b) {
      M(a, a) += m10[i];
    } else {
      M(a, b) += 0.5 * m10[i];
      M(b, a) += 0.5 * m10[i];
    }
  }
  return M;
}

}  // namespace sospnp::detail
