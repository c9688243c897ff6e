// Lanes of doubles for the per-point kernels of cost.cc and generalized_cost.cc: 8, 4 and 2
// doubles as one value, unaligned loads and stores, and packed points (x0 y0 z0 x1 ...) split into
// their x, y and z lanes. Two implementations of the same lane-wise arithmetic:
// - with GNU C extensions (SOSPNP_GNU_EXT, simd/dispatch.h): GCC/Clang vector types, lowered by the
//   compiler to the registers of the copy it compiles;
// - portable (MSVC, or a build with SOSPNP_PORTABLE): a struct of W doubles whose operators loop
//   over the lanes, which the compiler may vectorise for its target (NEON on aarch64).
// Kernels use only the operators, select(m, a, b) (lane-wise m ? a : b) and keep(x, m) (x where m,
// else +0): the same operations lane by lane in both, and the split moves values only.
#pragma once

#include <cstring>

#include "simd/dispatch.h"

#ifdef SOSPNP_SIMD_X86
#include <immintrin.h>
#define SOSPNP_LANES_AVX512 1
#endif

#ifdef SOSPNP_GNU_EXT
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // lanes in always-inline helpers only: no call ABI
#endif

namespace sospnp::detail::lanes {

#define SOSPNP_LANES_INLINE SOSPNP_ALWAYS_INLINE

#ifdef SOSPNP_GNU_EXT
typedef double V8 __attribute__((vector_size(64)));
typedef double V4 __attribute__((vector_size(32)));
typedef double V2 __attribute__((vector_size(16)));
typedef long long I8 __attribute__((vector_size(64)));
typedef long long I4 __attribute__((vector_size(32)));
typedef long long I2 __attribute__((vector_size(16)));
#else
// Lane-wise comparison results: -1 (all bits set) or 0, as GNU vector comparisons give.
template <int W>
struct Mask {
  long long v[W];
  long long& operator[](int l) { return v[l]; }
  long long operator[](int l) const { return v[l]; }
};
template <int W>
struct Vec {
  double v[W];
  double& operator[](int l) { return v[l]; }
  double operator[](int l) const { return v[l]; }
};
#define SOSPNP_LANES_BINARY(T, OP, R)                         \
  template <int W>                                            \
  SOSPNP_LANES_INLINE R operator OP(const T& a, const T& b) { \
    R r;                                                      \
    for (int l = 0; l < W; ++l) r[l] = a[l] OP b[l];          \
    return r;                                                 \
  }                                                           \
  template <int W>                                            \
  SOSPNP_LANES_INLINE R operator OP(const T& a, double b) {   \
    R r;                                                      \
    for (int l = 0; l < W; ++l) r[l] = a[l] OP b;             \
    return r;                                                 \
  }                                                           \
  template <int W>                                            \
  SOSPNP_LANES_INLINE R operator OP(double a, const T& b) {   \
    R r;                                                      \
    for (int l = 0; l < W; ++l) r[l] = a OP b[l];             \
    return r;                                                 \
  }
SOSPNP_LANES_BINARY(Vec<W>, +, Vec<W>)
SOSPNP_LANES_BINARY(Vec<W>, -, Vec<W>)
SOSPNP_LANES_BINARY(Vec<W>, *, Vec<W>)
SOSPNP_LANES_BINARY(Vec<W>, /, Vec<W>)
#undef SOSPNP_LANES_BINARY
#define SOSPNP_LANES_COMPARE(OP)                                              \
  template <int W>                                                            \
  SOSPNP_LANES_INLINE Mask<W> operator OP(const Vec<W>& a, const Vec<W>& b) { \
    Mask<W> r;                                                                \
    for (int l = 0; l < W; ++l) r[l] = a[l] OP b[l] ? -1 : 0;                 \
    return r;                                                                 \
  }                                                                           \
  template <int W>                                                            \
  SOSPNP_LANES_INLINE Mask<W> operator OP(const Vec<W>& a, double b) {        \
    Mask<W> r;                                                                \
    for (int l = 0; l < W; ++l) r[l] = a[l] OP b ? -1 : 0;                    \
    return r;                                                                 \
  }
SOSPNP_LANES_COMPARE(<)
SOSPNP_LANES_COMPARE(<=)
SOSPNP_LANES_COMPARE(>)
SOSPNP_LANES_COMPARE(>=)
SOSPNP_LANES_COMPARE(==)
#undef SOSPNP_LANES_COMPARE
template <int W>
SOSPNP_LANES_INLINE Vec<W> operator-(const Vec<W>& a) {
  Vec<W> r;
  for (int l = 0; l < W; ++l) r[l] = -a[l];
  return r;
}
template <int W>
SOSPNP_LANES_INLINE Vec<W>& operator+=(Vec<W>& a, const Vec<W>& b) {
  for (int l = 0; l < W; ++l) a[l] += b[l];
  return a;
}
template <int W>
SOSPNP_LANES_INLINE Mask<W> operator&(const Mask<W>& a, const Mask<W>& b) {
  Mask<W> r;
  for (int l = 0; l < W; ++l) r[l] = a[l] & b[l];
  return r;
}
template <int W>
SOSPNP_LANES_INLINE Mask<W> operator|(const Mask<W>& a, const Mask<W>& b) {
  Mask<W> r;
  for (int l = 0; l < W; ++l) r[l] = a[l] | b[l];
  return r;
}
template <int W>
SOSPNP_LANES_INLINE Mask<W> operator~(const Mask<W>& a) {
  Mask<W> r;
  for (int l = 0; l < W; ++l) r[l] = ~a[l];
  return r;
}
using V8 = Vec<8>;
using V4 = Vec<4>;
using V2 = Vec<2>;
using I8 = Mask<8>;
using I4 = Mask<4>;
using I2 = Mask<2>;
#endif

// Of each lane type: I, the integer lanes its comparisons give; W, its number of lanes.
template <class V>
struct Traits;
template <>
struct Traits<V8> {
  using I = I8;
  static constexpr int W = 8;
};
template <>
struct Traits<V4> {
  using I = I4;
  static constexpr int W = 4;
};
template <>
struct Traits<V2> {
  using I = I2;
  static constexpr int W = 2;
};

template <class V>
SOSPNP_LANES_INLINE V loadv(const double* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <class V>
SOSPNP_LANES_INLINE void storev(double* p, const V& v) {
  std::memcpy(p, &v, sizeof v);
}

// Lane-wise m ? a : b, and x where m else +0 (the bits of x and m, anded).
#ifdef SOSPNP_GNU_EXT
template <class V, class I>
SOSPNP_LANES_INLINE V select(const I& m, const V& a, const V& b) {
  return m ? a : b;
}
template <class V, class I>
SOSPNP_LANES_INLINE V keep(const V& x, const I& m) {
  return (V)((I)x & m);
}
#else
template <int W>
SOSPNP_LANES_INLINE Vec<W> select(const Mask<W>& m, const Vec<W>& a, const Vec<W>& b) {
  Vec<W> r;
  for (int l = 0; l < W; ++l) r[l] = m[l] ? a[l] : b[l];
  return r;
}
template <int W>
SOSPNP_LANES_INLINE Vec<W> keep(const Vec<W>& x, const Mask<W>& m) {
  Vec<W> r;
  for (int l = 0; l < W; ++l) r[l] = m[l] ? x[l] : 0.0;
  return r;
}
#endif

// W packed points (3 W doubles from p) as their x, y and z lanes: with GCC two-input shuffles
// (the compiler's permutes for the copy's registers); elsewhere lane by lane.
#if defined(SOSPNP_GNU_EXT) && !defined(__clang__)
SOSPNP_LANES_INLINE void deinterleave(const double* p, V8& x, V8& y, V8& z) {
  const V8 v0 = loadv<V8>(p), v1 = loadv<V8>(p + 8), v2 = loadv<V8>(p + 16);
  x = __builtin_shuffle(__builtin_shuffle(v0, v1, I8{0, 3, 6, 9, 12, 15, 0, 0}), v2,
                        I8{0, 1, 2, 3, 4, 5, 10, 13});
  y = __builtin_shuffle(__builtin_shuffle(v0, v1, I8{1, 4, 7, 10, 13, 0, 0, 0}), v2,
                        I8{0, 1, 2, 3, 4, 8, 11, 14});
  z = __builtin_shuffle(__builtin_shuffle(v0, v1, I8{2, 5, 8, 11, 14, 0, 0, 0}), v2,
                        I8{0, 1, 2, 3, 4, 9, 12, 15});
}
SOSPNP_LANES_INLINE void deinterleave(const double* p, V4& x, V4& y, V4& z) {
  const V4 v0 = loadv<V4>(p), v1 = loadv<V4>(p + 4), v2 = loadv<V4>(p + 8);
  x = __builtin_shuffle(__builtin_shuffle(v0, v1, I4{0, 3, 6, 0}), v2, I4{0, 1, 2, 5});
  y = __builtin_shuffle(__builtin_shuffle(v0, v1, I4{1, 4, 7, 0}), v2, I4{0, 1, 2, 6});
  z = __builtin_shuffle(__builtin_shuffle(v0, v1, I4{2, 5, 0, 0}), v2, I4{0, 1, 4, 7});
}
SOSPNP_LANES_INLINE void deinterleave(const double* p, V2& x, V2& y, V2& z) {
  const V2 v0 = loadv<V2>(p), v1 = loadv<V2>(p + 2), v2 = loadv<V2>(p + 4);
  x = __builtin_shuffle(v0, v1, I2{0, 3});
  y = __builtin_shuffle(v0, v2, I2{1, 2});
  z = __builtin_shuffle(v1, v2, I2{0, 3});
}
#else
template <class V>
SOSPNP_LANES_INLINE void deinterleave(const double* p, V& x, V& y, V& z) {
  constexpr int kW = static_cast<int>(sizeof(V) / sizeof(double));
  for (int l = 0; l < kW; ++l) {
    x[l] = p[3 * l];
    y[l] = p[3 * l + 1];
    z[l] = p[3 * l + 2];
  }
}
#endif

#ifdef SOSPNP_LANES_AVX512
// The same for 8 points in AVX-512 registers (callers compiled for AVX-512).
__attribute__((target("avx512f"))) SOSPNP_LANES_INLINE void deinterleave512(const double* p, __m512d& a,
                                                                            __m512d& b, __m512d& c) {
  const __m512d v0 = _mm512_loadu_pd(p), v1 = _mm512_loadu_pd(p + 8), v2 = _mm512_loadu_pd(p + 16);
  const __m512i ma = _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0),
                na = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13);
  const __m512i mb = _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0),
                nb = _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14);
  const __m512i mc = _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0),
                nc = _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15);
  a = _mm512_permutex2var_pd(_mm512_permutex2var_pd(v0, ma, v1), na, v2);
  b = _mm512_permutex2var_pd(_mm512_permutex2var_pd(v0, mb, v1), nb, v2);
  c = _mm512_permutex2var_pd(_mm512_permutex2var_pd(v0, mc, v1), nc, v2);
}
#endif

}  // namespace sospnp::detail::lanes

#ifdef SOSPNP_GNU_EXT
#pragma GCC diagnostic pop
#endif
