// Camera models: the fast undistortion (Camera::pixels_to_bearings) against the projection it
// inverts, over and beyond the image for every model, and against the careful per-point path on
// hard points; the portable, AVX2 and AVX-512 copies of its chunk kernels give the same bits, as
// does a point alone or among other chunk mates; points without an inverse give NaN.
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "harness.h"
#include "simd/dispatch.h"
#include "sospnp/camera.h"

namespace {

struct Model {
  const char* name;
  const char* model;
  double f;
  std::vector<double> dist;
};

const std::vector<Model> kModels = {
    {"opencv k1", "opencv", 900, {-0.28, 0, 0, 0}},
    {"opencv k1 k2", "opencv", 900, {-0.12, 0.03, 0, 0}},
    {"opencv 5", "opencv", 900, {-0.28, 0.09, 1.2e-3, -8e-4, -0.012}},
    {"opencv 8", "opencv", 900, {-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002}},
    {"opencv 12",
     "opencv",
     900,
     {-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002, 1.5e-3, -4e-4, -1.1e-3, 3e-4}},
    {"opencv 14",
     "opencv",
     900,
     {-0.25, 0.08, 6e-4, 1.1e-3, -0.01, 0.05, 0.01, 0.002, 1.5e-3, -4e-4, -1.1e-3, 3e-4, 0.012, -0.008}},
    {"fisheye", "fisheye", 420, {0.06, -0.015, 0.004, -0.0008}},
    {"thin prism fisheye", "thin_prism_fisheye", 420, {0.05, -0.012, 6e-4, -4e-4, 0.003, -6e-4, 5e-4, -3e-4}},
};

}  // namespace

int main() {
  using sospnp::Camera;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  const int n = 20011;  // chunks of 64 and a ragged tail
  for (const Model& m : kModels) {
    const Camera cam = Camera::make(m.model, m.f, m.f * 1.01, 645.3, 478.9, 0.0, m.dist);
    // pixels over the image and a margin of 300 px beyond it
    std::vector<double> px(2 * n), a(3 * n), b(3 * n);
    for (int i = 0; i < n; ++i) {
      px[2 * i] = -300 + 1880 * U(rng);
      px[2 * i + 1] = -300 + 1560 * U(rng);
    }
    const int prev = sospnp::detail::set_simd_limit(0);
    cam.pixels_to_bearings(px.data(), n, a.data());
    for (int mode : {1, 2}) {  // AVX2, AVX-512 (where the CPU has them)
      sospnp::detail::set_simd_limit(mode);
      cam.pixels_to_bearings(px.data(), n, b.data());
      CHECK(std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0, "%s: SIMD copy %d differs",
            m.name, mode);
    }
    sospnp::detail::set_simd_limit(prev);
    // round trip: project(bearing) = pixel for every point with a bearing
    double worst = 0, worst_norm = 0;
    int finite = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d B(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
      if (!B.allFinite()) continue;
      ++finite;
      const Eigen::Vector2d back = cam.project(B);
      worst = std::max(worst, (back - Eigen::Vector2d(px[2 * i], px[2 * i + 1])).norm());
      worst_norm = std::max(worst_norm, std::abs(B.norm() - 1.0));
      // one point alone: the same bits
      const Eigen::Vector3d one = cam.pixel_to_bearing(Eigen::Vector2d(px[2 * i], px[2 * i + 1]));
      if (i % 101 == 0) CHECK(one == B, "%s: point %d alone differs", m.name, i);
    }
    std::printf("%-20s finite %5d / %d  max round trip %.2e px  max | |b| - 1 | %.1e\n", m.name, finite, n,
                worst, worst_norm);
    CHECK(worst < 3e-12, "%s: round trip %.3e px", m.name, worst);
    CHECK(worst_norm < 1e-15, "%s: norm %.3e", m.name, worst_norm);
    CHECK(finite > n / 3, "%s: only %d bearings", m.name, finite);
  }
  // hard points: the corners of the image (and 40 px beyond), its border and, for the k1-only
  // camera, radii just inside its fold. The fast path (chunks, iterations until the chunk passes)
  // against the careful per-point path (Camera::undistort: safeguarded / damped Newton) and an
  // independent bearing (std::sin / std::cos for fisheye models); the same bits whatever the
  // other points of the chunk (shuffled order) and in every SIMD copy.
  for (const Model& m : kModels) {
    const double fy = m.f * 1.01, cx = 645.3, cy = 478.9;
    const Camera cam = Camera::make(m.model, m.f, fy, cx, cy, 0.0, m.dist);
    const bool fish = std::string(m.model) != "opencv";
    const bool radial = m.dist.size() == 4 && m.dist[2] == 0 && m.dist[3] == 0;
    const double w = fish ? 880 : 1280, h = fish ? 660 : 960, x0 = fish ? cx - 440 : 0,
                 y0 = fish ? cy - 330 : 0;
    std::vector<double> px;
    for (int i = 0; i < 4000; ++i) {  // 80 x 80 px around each corner
      const int c = i % 4;
      px.push_back(x0 + (c & 1 ? w : 0) + 80 * (U(rng) - 0.5));
      px.push_back(y0 + (c & 2 ? h : 0) + 80 * (U(rng) - 0.5));
    }
    for (int i = 0; i < 2000; ++i) {  // the border
      const double t = U(rng);
      const int e = i % 4;
      px.push_back(e == 0 ? x0 + w * t : e == 1 ? x0 + w : e == 2 ? x0 + w * t : x0);
      px.push_back(e == 0 ? y0 : e == 1 ? y0 + h * t : e == 2 ? y0 + h : y0 + h * t);
    }
    if (radial && m.dist[1] == 0) {  // r_d = r (1 + k1 r^2): radii within 1e-9 .. 1e-3 of the fold
      const double k1 = m.dist[0], rf = 1 / std::sqrt(-3 * k1), rdmax = rf * (1 + k1 * rf * rf);
      for (int i = 0; i < 2000; ++i) {
        const double rd = rdmax * (1 - std::pow(10.0, -9 + 6 * U(rng))), phi = 6.283185307179586 * U(rng);
        px.push_back(cx + m.f * rd * std::cos(phi));
        px.push_back(cy + fy * rd * std::sin(phi));
      }
    }
    const int nh = static_cast<int>(px.size() / 2);
    std::vector<double> fast(3 * nh), again(3 * nh);
    cam.pixels_to_bearings(px.data(), nh, fast.data());
    // shuffled: each point among other chunk mates
    std::vector<int> perm(nh);
    for (int i = 0; i < nh; ++i) perm[i] = i;
    std::shuffle(perm.begin(), perm.end(), rng);
    std::vector<double> pxs(2 * nh);
    for (int i = 0; i < nh; ++i) {
      pxs[2 * i] = px[2 * perm[i]];
      pxs[2 * i + 1] = px[2 * perm[i] + 1];
    }
    const int prev = sospnp::detail::set_simd_limit(0);  // and the portable copy
    cam.pixels_to_bearings(pxs.data(), nh, again.data());
    sospnp::detail::set_simd_limit(prev);
    int moved = 0, disagree = 0, careful_only = 0, fast_only = 0;
    double worst = 0;
    for (int i = 0; i < nh; ++i) {
      const Eigen::Map<const Eigen::Vector3d> B(fast.data() + 3 * i);
      const Eigen::Vector3d S(again[3 * i], again[3 * i + 1], again[3 * i + 2]);
      const Eigen::Vector3d F(fast[3 * perm[i]], fast[3 * perm[i] + 1], fast[3 * perm[i] + 2]);
      moved += !(S == F || (!S.allFinite() && !F.allFinite()));
      if (i % 7 == 0) {  // one point alone
        const Eigen::Vector3d one = cam.pixel_to_bearing(Eigen::Vector2d(px[2 * i], px[2 * i + 1]));
        moved += !(one == Eigen::Vector3d(B) || (!one.allFinite() && !B.allFinite()));
      }
      // the careful path
      const double yd = (px[2 * i + 1] - cy) / fy, xd = (px[2 * i] - cx) / m.f;
      bool ok = false;
      const Eigen::Vector2d xu = cam.undistort(Eigen::Vector2d(xd, yd), &ok);
      if (ok && fish && !(xu.norm() <= 3.141592653589793)) ok = false;
      if (!ok) {
        fast_only += B.allFinite();
        continue;
      }
      Eigen::Vector3d C;
      if (fish) {
        const double th = xu.norm();
        C << (th > 0 ? std::sin(th) / th : 1.0) * xu[0], (th > 0 ? std::sin(th) / th : 1.0) * xu[1],
            std::cos(th);
      } else {
        C = Eigen::Vector3d(xu[0], xu[1], 1.0).normalized();
      }
      if (!B.allFinite()) {
        ++careful_only;
        continue;
      }
      // both meet |distort(x) - x_d| <= 1e-15 |(x_d, 1)|: they may differ by 2e-15 |(x_d, 1)| |J^-1|
      // (first order; near the fold |J^-1| is large) and the rounding of x_d (the tilt); the bound
      // 2e-14 (1 + |J^-1|) leaves a factor 3 or more
      Eigen::Matrix2d J;
      cam.distort(xu, &J);
      const double cond = J.inverse().norm(), d = (B - C).norm() / (2e-14 * (1 + cond));
      worst = std::max(worst, d);
      disagree += !(d <= 1);
    }
    std::printf("%-20s hard points %5d  max |fast - careful| / bound %.2f  careful only %d  fast only %d\n",
                m.name, nh, worst, careful_only, fast_only);
    CHECK(moved == 0, "%s: %d hard points change with their chunk mates, alone or in the portable copy",
          m.name, moved);
    CHECK(disagree == 0, "%s: %d hard points differ from the careful path beyond the bound (max %.2f)",
          m.name, disagree, worst);
    CHECK(careful_only == 0, "%s: %d hard points NaN in the fast path but not in the careful one", m.name,
          careful_only);
    // radial-only models: the same branch contract, NaN exactly where the careful path has none
    if (radial) CHECK(fast_only == 0, "%s: %d hard points with a bearing beyond the fold", m.name, fast_only);
  }
  // pinhole: the vectorised loop gives the bits of Eigen's (K^-1 [u, v, 1]).normalized() (FullPivLU
  // inverse, as the K path always computed), in every copy, far beyond the image as well.
  {
    const Camera cam = Camera::make("pinhole", 812.5, 790.25, 640.1, 355.7, 1.5, {});
    const Eigen::Matrix3d Kinv = Eigen::FullPivLU<Eigen::Matrix3d>(cam.K()).inverse();
    const int np = 1031;  // chunks of 64 and a ragged tail
    std::vector<double> px(2 * np), a(3 * np), b(3 * np);
    for (int i = 0; i < np; ++i) {
      px[2 * i] = -1e4 + 2e4 * U(rng);
      px[2 * i + 1] = -1e4 + 2e4 * U(rng);
    }
    const int prev = sospnp::detail::set_simd_limit(0);
    cam.pixels_to_bearings(px.data(), np, a.data());
    int differ = 0;
    for (int mode : {1, 2}) {  // AVX2, AVX-512 (where the CPU has them)
      sospnp::detail::set_simd_limit(mode);
      cam.pixels_to_bearings(px.data(), np, b.data());
      for (int i = 0; i < np; ++i) {
        const Eigen::Vector3d ref = (Kinv * Eigen::Vector3d(px[2 * i], px[2 * i + 1], 1.0)).normalized();
        for (int k = 0; k < 3; ++k)
          differ += !sospnp_test::same_bits_or_ulps(ref[k], a[3 * i + k], 1.0) ||
                    !sospnp_test::same_bits_or_ulps(ref[k], b[3 * i + k], 1.0);
      }
    }
    sospnp::detail::set_simd_limit(prev);
    CHECK(differ == 0, "pinhole: %d of %d bearing coordinates differ from Eigen's normalized()", differ,
          3 * np);
  }
  // beyond the fold of r_d = r (1 + k1 r^2), k1 < 0: r_fold = 1 / sqrt(-3 k1), no inverse beyond
  {
    const double k1 = -0.28, f = 900, rf = 1 / std::sqrt(-3 * k1), rdmax = rf * (1 + k1 * rf * rf);
    const Camera cam = Camera::make("opencv", f, f, 0, 0, 0, {k1, 0, 0, 0});
    int bad = 0;
    for (int i = 0; i < 2000; ++i) {
      const double rd = 1.5 * rdmax * U(rng), phi = 6.283185307179586 * U(rng);
      if (std::abs(rd - rdmax) < 1e-6) continue;
      const Eigen::Vector3d B =
          cam.pixel_to_bearing(Eigen::Vector2d(f * rd * std::cos(phi), f * rd * std::sin(phi)));
      if (rd > rdmax) {
        bad += B.allFinite();
      } else {
        const double r = std::hypot(B[0], B[1]) / B[2];
        bad += !(B.allFinite() && r < rf && std::abs(r * (1 + k1 * r * r) - rd) < 1e-14);
      }
    }
    CHECK(bad == 0, "fold: %d points wrong (NaN expected beyond r_d = %.6f)", bad, rdmax);
  }
  return sospnp_test::report();
}
