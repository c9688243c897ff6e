#include "geometry/line_cost.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "simd/dispatch.h"
#ifdef SOSPNP_SIMD_X86
#include <immintrin.h>
#endif

// The lines' blocks: their moments in one pass over the lines (line_moments, an AVX-512 copy of
// the accumulation with the bits of the plain one), the rest in plain loops; the points go
// through build_cost's SIMD pass.

namespace sospnp::detail {

namespace {
double line_weight(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index j) {
  return v.size() == 0 ? 1.0 : v[j];
}

constexpr int kLineChunk = 16;  // lines per call of the accumulation kernel
struct LineChunk {
  alignas(64) double nn[kLineChunk][8];         // sym(n n^T): 00 01 02 11 12 22, 0, 0
  alignas(64) double beta[2 * kLineChunk][16];  // v (sym(p p^T), p, 1), zeros after 10
};
// N (6 x 10 column-major) += sum nn_l beta^T; S += sum beta: per entry the products and sums of
// a point-by-point pass in its order (no FMA), so every copy gives the same bits.
void accumulate_lines_base(const LineChunk& c, int lines, double* N, double* S) {
  for (int l = 0; l < lines; ++l)
    for (int k = 0; k < 2; ++k) {
      const double* b = c.beta[2 * l + k];
      for (int col = 0; col < 10; ++col) {
        S[col] += b[col];
        for (int a = 0; a < 6; ++a) N[6 * col + a] += c.nn[l][a] * b[col];
      }
    }
}
#ifdef SOSPNP_SIMD_X86
__attribute__((target("avx512f"))) void accumulate_lines_512(const LineChunk& c, int lines, double* N,
                                                             double* S) {
  // Entry e = 6 col + a of N in lane e mod 8 of register e / 8 (60 entries, 4 lanes of padding):
  // n n^T and beta spread to those lanes by permutes; mul and add by their rounding intrinsics,
  // which the compiler does not contract into FMAs (the maskz forms: GCC 12's plain ones warn).
  __m512d acc[8];
  for (int i = 0; i < 7; ++i) acc[i] = _mm512_loadu_pd(N + 8 * i);
  acc[7] = _mm512_maskz_loadu_pd(0x0f, N + 56);
  __m512d s_lo = _mm512_loadu_pd(S);
  __m512d s_hi = _mm512_maskz_loadu_pd(0x03, S + 8);
  __m512i ia[8], ic[8];
  for (int i = 0; i < 8; ++i) {
    alignas(64) long long a[8], cc[8];
    for (int l = 0; l < 8; ++l) {
      const int e = std::min(8 * i + l, 59);
      a[l] = e % 6, cc[l] = e / 6;
    }
    ia[i] = _mm512_load_si512(a), ic[i] = _mm512_load_si512(cc);
  }
  for (int l = 0; l < lines; ++l) {
    const __m512d nn = _mm512_load_pd(c.nn[l]);
    __m512d nr[8];
    for (int i = 0; i < 8; ++i) nr[i] = _mm512_maskz_permutexvar_pd(0xff, ia[i], nn);
    for (int k = 0; k < 2; ++k) {
      const __m512d b_lo = _mm512_load_pd(c.beta[2 * l + k]), b_hi = _mm512_load_pd(c.beta[2 * l + k] + 8);
      s_lo = _mm512_maskz_add_round_pd(0xff, s_lo, b_lo, _MM_FROUND_CUR_DIRECTION);
      s_hi = _mm512_maskz_add_round_pd(0xff, s_hi, b_hi, _MM_FROUND_CUR_DIRECTION);
      for (int i = 0; i < 8; ++i) {
        const __m512d br = _mm512_permutex2var_pd(b_lo, ic[i], b_hi);
        acc[i] = _mm512_maskz_add_round_pd(
            0xff, acc[i], _mm512_maskz_mul_round_pd(0xff, nr[i], br, _MM_FROUND_CUR_DIRECTION),
            _MM_FROUND_CUR_DIRECTION);
      }
    }
  }
  for (int i = 0; i < 7; ++i) _mm512_storeu_pd(N + 8 * i, acc[i]);
  _mm512_mask_storeu_pd(N + 56, 0x0f, acc[7]);
  _mm512_storeu_pd(S, s_lo);
  _mm512_mask_storeu_pd(S + 8, 0x03, s_hi);
}
#endif

}  // namespace

// The rank-one moments of the lines' points (cost.h): weights v / wmax, points shifted by o.
// One pass over the lines, on the stack: chunks of lines' n n^T and v beta (beta = (sym(p p^T),
// p, 1)), then N += n n^T (v beta)^T and S += v beta per point (AVX-512 where the CPU has it).
// Every copy gives the bits of a plain point-by-point sum (the same products, summed per entry
// in the points' order): summing a line's two beta first would halve the products but move the
// last bits, enough to flip the tie between the exact poses of a minimal sample.
RankOneMoments line_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                            const Eigen::Ref<const Eigen::VectorXd>& line_weights, double wmax,
                            const Eigen::Vector3d& o, bool normals_are_unit) {
  RankOneMoments out;
  LineChunk c;
  int filled = 0;
  auto flush = [&] {
#ifdef SOSPNP_SIMD_X86
    if (simd_level() >= 2) {
      accumulate_lines_512(c, filled, out.N.data(), out.S.data());
      filled = 0;
      return;
    }
#endif
    accumulate_lines_base(c, filled, out.N.data(), out.S.data());
    filled = 0;
  };
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    const double v = line_weight(line_weights, j) / wmax;
    if (!(v > 0)) continue;
    const Eigen::Vector3d n = normals_are_unit ? Eigen::Vector3d(normals.col(j)) : unit(normals.col(j));
    double* nn = c.nn[filled];
    nn[0] = n[0] * n[0], nn[1] = n[0] * n[1], nn[2] = n[0] * n[2], nn[3] = n[1] * n[1];
    nn[4] = n[1] * n[2], nn[5] = n[2] * n[2], nn[6] = 0, nn[7] = 0;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d p = lines3d.col(2 * j + k) - o;
      double* b = c.beta[2 * filled + k];
      b[0] = p[0] * p[0] * v, b[1] = p[0] * p[1] * v, b[2] = p[0] * p[2] * v, b[3] = p[1] * p[1] * v;
      b[4] = p[1] * p[2] * v, b[5] = p[2] * p[2] * v, b[6] = p[0] * v, b[7] = p[1] * v, b[8] = p[2] * v;
      b[9] = v;
      for (int r = 10; r < 16; ++r) b[r] = 0;
    }
    if (++filled == kLineChunk) flush();
  }
  if (filled) flush();
  return out;
}

Eigen::Matrix3Xd unit_columns(const Eigen::Ref<const Eigen::Matrix3Xd>& normals) {
  Eigen::Matrix3Xd out(3, normals.cols());
  for (Eigen::Index j = 0; j < normals.cols(); ++j) out.col(j) = unit(normals.col(j));
  return out;
}

PointLineShift point_line_shift(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                const Eigen::Ref<const Eigen::VectorXd>& weights,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                const Eigen::Ref<const Eigen::VectorXd>& line_weights) {
  PointLineShift out;
  const Eigen::Index n = points.cols(), m = lines3d.cols() / 2;
  const bool weighted = weights.size() == n && n > 0;
  // The weights relative to the largest of both kinds (cost.h: the factor goes into trace_norm).
  double wmax = 0;
  if (n > 0) wmax = weighted ? weights.maxCoeff() : 1.0;
  if (m > 0) wmax = std::max(wmax, line_weights.size() == m ? line_weights.maxCoeff() : 1.0);
  if (!(wmax > 0)) wmax = 1.0;
  out.wmax = wmax;
  // The shift: the first point that counts, else the first point of the first line that counts.
  for (Eigen::Index i = 0; i < n && out.first_point < 0; ++i)
    if (!weighted || weights[i] > 0) out.first_point = i;
  if (out.first_point >= 0) {
    out.origin = points.col(out.first_point);
  } else {
    for (Eigen::Index j = 0; j < m && out.first_line < 0; ++j)
      if (line_weight(line_weights, j) > 0) out.first_line = j;
    if (out.first_line >= 0) out.origin = lines3d.col(2 * out.first_line);
  }
  return out;
}

Cost build_point_line_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                           const Eigen::Ref<const Eigen::VectorXd>& weights,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights, bool normals_are_unit) {
  const bool weighted = weights.size() == points.cols() && points.cols() > 0;
  const PointLineShift sh = point_line_shift(points, weights, lines3d, line_weights);
  const double wmax = sh.wmax;
  const Eigen::Vector3d origin = sh.origin;
  const RankOneMoments lines = line_moments(lines3d, normals, line_weights, wmax, origin, normals_are_unit);
  if (weighted) return build_cost(points, bearings, weights, wmax, origin, &lines);
  // Unweighted points enter build_cost's pass with weight 1, not 1 / wmax: when the lines'
  // weights set wmax, the points' unit weights go in explicitly.
  if (wmax != 1.0)
    return build_cost(points, bearings, Eigen::VectorXd::Ones(points.cols()), wmax, origin, &lines);
  return build_cost(points, bearings, Eigen::VectorXd(), wmax, origin, &lines);
}

double line_eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& unit_normals,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, int* positive_depths) {
  // x = R (P - o) + (t + R o): the shifted points, as eq1_cost (accurate for tiny residuals).
  const Eigen::Vector3d t_shift = t + R * cost.origin;
  double e = 0;
  int count = 0;
  for (Eigen::Index j = 0; j < unit_normals.cols(); ++j) {
    const Eigen::Vector3d n = unit_normals.col(j);
    const double v = line_weight(line_weights, j);
    const Eigen::Vector3d x0 = R * (lines3d.col(2 * j) - cost.origin) + t_shift;
    const Eigen::Vector3d x1 = R * (lines3d.col(2 * j + 1) - cost.origin) + t_shift;
    count += (x0[2] > 0) + (x1[2] > 0);
    if (v > 0) {
      const double d0 = n.dot(x0), d1 = n.dot(x1);
      e += v * d0 * d0;
      e += v * d1 * d1;
    }
  }
  if (positive_depths) *positive_depths = count;
  return e;
}

namespace {

// dd = sum v d d^T is singular to 1e-12 (its middle eigenvalue against the largest): the lines
// all parallel. dd is positive semidefinite, e0 <= e1 <= e2, and the sum c2 of its principal
// 2x2 minors is e0 e1 + e0 e2 + e1 e2, between e1 e2 and 3 e1 e2, with e2 <= tr: so c2 > 3e-6 tr^2
// proves e1 > 1e-6 e2, a million times the threshold and far beyond the eigenvalues' rounding
// (~1e-16 tr): the eigenvalues, which decide only the cases near singular, give the same answer.
bool directions_all_parallel(const Eigen::Matrix3d& dd) {
  const double tr = dd.trace();
  const double c2 = dd(0, 0) * dd(1, 1) - dd(0, 1) * dd(1, 0) + dd(0, 0) * dd(2, 2) - dd(0, 2) * dd(2, 0) +
                    dd(1, 1) * dd(2, 2) - dd(1, 2) * dd(2, 1);
  if (c2 > 3e-6 * tr * tr) return false;
  const Eigen::Vector3d ev =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(dd, Eigen::EigenvaluesOnly).eigenvalues();
  return ev[1] <= 1e-12 * ev[2];
}

// A pair of lines (the first two that count) that settles lines_leave_pose_free's answer as
// false without its passes, when far from both of its tolerances. At sin^2 s of each other,
// v1 v2 s / (v1 + v2) is a lower bound on dd's middle eigenvalue (Weyl: the other lines add a
// PSD term) and sv an upper bound on its largest, so a ratio > 1e-6 is not all parallel (1e-12).
// Skew at distance delta, every point y has distances to the two lines summing to >= delta, so
// dist2 >= min(v1, v2) delta^2 / 2 whatever y, and the spread s2 <= spread / sv: min(v1, v2)
// delta^2 > 1e-8 spread is not all through one point (1e-12). Both margins are far beyond the
// rounding of the full test; NaN or overflow fail them (the full test decides).
bool pair_fixes_pose(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, const Eigen::Vector3d& o) {
  const Eigen::Index m = lines3d.cols() / 2;
  Eigen::Index first[2] = {-1, -1};
  double sv = 0, spread = 0;  // as the full test sums them
  for (Eigen::Index j = 0; j < m; ++j) {
    const double v = line_weight(line_weights, j);
    if (!(v > 0)) continue;
    if (first[0] < 0) {
      first[0] = j;
    } else if (first[1] < 0) {
      first[1] = j;
    }
    const Eigen::Vector3d a = lines3d.col(2 * j) - o, c = lines3d.col(2 * j + 1) - o;
    spread += 0.5 * v * (a.squaredNorm() + c.squaredNorm());
    sv += v;
  }
  if (first[1] < 0) return false;
  const double v1 = line_weight(line_weights, first[0]), v2 = line_weight(line_weights, first[1]);
  const Eigen::Vector3d a1 = lines3d.col(2 * first[0]) - o, a2 = lines3d.col(2 * first[1]) - o;
  const Eigen::Vector3d e1 = (lines3d.col(2 * first[0] + 1) - o) - a1,
                        e2 = (lines3d.col(2 * first[1] + 1) - o) - a2;
  const Eigen::Vector3d w = e1.cross(e2);
  const double ww = w.squaredNorm(), g = w.dot(a2 - a1);
  const double sin2 = ww / (e1.squaredNorm() * e2.squaredNorm()), delta2 = g * g / ww;
  return v1 * v2 * sin2 > 1e-6 * (v1 + v2) * sv && std::min(v1, v2) * delta2 > 1e-8 * spread;
}

}  // namespace

bool lines_leave_pose_free(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights, bool shortcut) {
  // D = sum v (I - d d^T) (d the unit direction): singular iff all lines are parallel. Else the
  // point y nearest to all lines (least squares) and its mean squared distance to them.
  const Eigen::Index m = lines3d.cols() / 2;
  Eigen::Matrix3d D = Eigen::Matrix3d::Zero(), dd = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero(), mean = Eigen::Vector3d::Zero();
  double sv = 0, spread = 0;
  const Eigen::Vector3d o = m > 0 ? Eigen::Vector3d(lines3d.col(0)) : Eigen::Vector3d::Zero();
  if (shortcut && pair_fixes_pose(lines3d, line_weights, o)) return false;  // most calls
  Eigen::Matrix3Xd dirs(3, m);  // the unit directions, for the second pass
  for (Eigen::Index j = 0; j < m; ++j) {
    const double v = line_weight(line_weights, j);
    if (!(v > 0)) continue;
    const Eigen::Vector3d a = lines3d.col(2 * j) - o, c = lines3d.col(2 * j + 1) - o;
    const Eigen::Vector3d d = unit(c - a);
    dirs.col(j) = d;
    const Eigen::Matrix3d Pj = Eigen::Matrix3d::Identity() - d * d.transpose();
    D += v * Pj;
    dd += v * d * d.transpose();
    b += v * Pj * a;
    mean += 0.5 * v * (a + c);
    spread += 0.5 * v * (a.squaredNorm() + c.squaredNorm());
    sv += v;
  }
  if (!(sv > 0)) return true;
  if (directions_all_parallel(dd)) return true;
  const Eigen::Vector3d y = D.inverse() * b;
  double dist2 = 0;
  for (Eigen::Index j = 0; j < m; ++j) {
    const double v = line_weight(line_weights, j);
    if (!(v > 0)) continue;
    const Eigen::Vector3d a = lines3d.col(2 * j) - o;
    const Eigen::Vector3d d = dirs.col(j);
    dist2 += v * (y - a - d * d.dot(y - a)).squaredNorm();
  }
  mean /= sv;
  const double s2 = spread / sv - mean.squaredNorm();  // the lines' points' spread
  return dist2 / sv <= 1e-12 * std::max(s2, 0.0);      // all through y
}

}  // namespace sospnp::detail
