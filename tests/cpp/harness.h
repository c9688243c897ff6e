// Shared by the C++ test programs: a tiny CHECK harness (no framework dependency; each program
// prints "N passed, N failed") and synthetic PnP instances.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <utility>
#include <vector>

#include "sos/gram.h"
#include "sos/quartic.h"
#include "sos/sphere_newton.h"

namespace sospnp_test {

inline int g_pass = 0, g_fail = 0;

#define CHECK(cond, ...)                                          \
  do {                                                            \
    if (cond) {                                                   \
      ++sospnp_test::g_pass;                                      \
    } else {                                                      \
      ++sospnp_test::g_fail;                                      \
      std::printf("FAIL %s:%d: %s  ", __FILE__, __LINE__, #cond); \
      std::printf(__VA_ARGS__);                                   \
      std::printf("\n");                                          \
    }                                                             \
  } while (0)

// Our kernels against Eigen's expressions: the same bits on x86-64, where neither side fuses a
// multiply-add (docs/platforms.md, "Bit identity"); elsewhere (aarch64) Eigen's NEON products are
// fused multiply-adds, so the two may differ in the last bits: within 8 ulps of the larger
// magnitude of the two values or of `scale` (a size of the terms that were summed).
inline bool same_bits_or_ulps(double a, double b, double scale = 0.0) {
#if defined(__x86_64__) || defined(_M_X64)
  (void)scale;
  return a == b || (a != a && b != b);
#else
  if (a == b || (a != a && b != b)) return true;
  const double m = std::max({std::abs(a), std::abs(b), std::abs(scale)});
  return std::abs(a - b) <= 8 * 2.220446049250313e-16 * m;
#endif
}

struct Instance {
  Eigen::Matrix3Xd X, U;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

// Points in the camera-frame box [-2,2]x[-2,2]x[4,8] (planar: on z = 6 + 0.2x - 0.1y), a random
// pose, pixels at f = 800 with Gaussian noise, unit bearings.
inline Instance make_instance(std::mt19937& rng, int n, double noise_px, bool planar = false) {
  std::uniform_real_distribution<double> ux(-2, 2), uz(4, 8);
  std::normal_distribution<double> nd(0, 1);
  Instance in;
  Eigen::Vector4d qv(nd(rng), nd(rng), nd(rng), nd(rng));
  in.R = sospnp::detail::quaternion_to_rotation(qv);
  in.t = Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
  in.X.resize(3, n);
  in.U.resize(3, n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d xc(ux(rng), ux(rng), uz(rng));
    if (planar) xc.z() = 6.0 + 0.2 * xc.x() - 0.1 * xc.y();
    in.X.col(i) = in.R.transpose() * (xc - in.t);
    Eigen::Vector2d px(800 * xc.x() / xc.z() + noise_px * nd(rng),
                       800 * xc.y() / xc.z() + noise_px * nd(rng));
    in.U.col(i) = Eigen::Vector3d(px.x() / 800, px.y() / 800, 1.0).normalized();
  }
  return in;
}

// Independent oracle for the minimum (sign = +1) or maximum (sign = -1) of a form on the unit
// sphere: dense random sampling, then Newton polish of the 30 best samples; the extremiser goes
// to *qbest when given.
template <int V>
inline double brute_force_extremum(const sospnp::detail::QuarticForm<V>& f, std::mt19937& rng, int samples,
                                   double sign = 1.0, Eigen::Matrix<double, V, 1>* qbest = nullptr) {
  using Vec = Eigen::Matrix<double, V, 1>;
  std::normal_distribution<double> nd(0, 1);
  const sospnp::detail::QuarticForm<V> g(sign * f.G);
  std::vector<std::pair<double, Vec>> s;
  s.reserve(samples);
  for (int k = 0; k < samples; ++k) {
    Vec q;
    for (int a = 0; a < V; ++a) q[a] = nd(rng);
    q.normalize();
    s.emplace_back(g.value(q), q);
  }
  const int keep = std::min(30, samples);
  std::partial_sort(s.begin(), s.begin() + keep, s.end(),
                    [](const auto& x, const auto& y) { return x.first < y.first; });
  double best = 1e300;
  for (int k = 0; k < keep; ++k) {
    double v;
    const Vec q = sospnp::detail::sphere_newton<V>(g, s[k].second, &v);
    if (v < best) {
      best = v;
      if (qbest) *qbest = q;
    }
  }
  return sign * best;
}

inline double brute_force_min(const sospnp::detail::Quartic4& f, std::mt19937& rng,
                              Eigen::Vector4d* qbest = nullptr, int samples = 20000) {
  return brute_force_extremum<4>(f, rng, samples, 1.0, qbest);
}

// A Gram matrix for given quartic coefficients: each coefficient on one entry.
inline Eigen::Matrix<double, 10, 10> gram_of(const Eigen::Matrix<double, 35, 1>& c) {
  const sospnp::detail::Basis4& B = sospnp::detail::Basis4::get();
  Eigen::Matrix<double, 10, 10> G = Eigen::Matrix<double, 10, 10>::Zero();
  std::array<bool, 35> done{};
  for (int i = 0; i < 10; ++i)
    for (int j = i; j < 10; ++j) {
      const int a = B.product[i][j];
      if (done[a]) continue;
      done[a] = true;
      if (i == j)
        G(i, i) = c[a];
      else
        G(i, j) = G(j, i) = 0.5 * c[a];
    }
  return G;
}

inline int report() {
  std::printf("%d passed, %d failed\n", g_pass, g_fail);
  return g_fail == 0 ? 0 : 1;
}

}  // namespace sospnp_test
