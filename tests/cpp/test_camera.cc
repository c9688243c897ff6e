// Camera models: the fast undistortion (Camera::pixels_to_bearings) against the projection it
// inverts, over and beyond the image for every model; the portable and the AVX2 copies of its
// chunk kernels give the same bits; points without an inverse give NaN.
#include <Eigen/LU>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "harness.h"
#include "sospnp/camera.h"

namespace sospnp::detail {
int set_camera_simd_mode(int mode);  // camera.cc's test hook: 0 portable copy, 1 AVX2 if present
}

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
    const int prev = sospnp::detail::set_camera_simd_mode(0);
    cam.pixels_to_bearings(px.data(), n, a.data());
    sospnp::detail::set_camera_simd_mode(1);
    cam.pixels_to_bearings(px.data(), n, b.data());
    sospnp::detail::set_camera_simd_mode(prev);
    CHECK(std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0, "%s: SIMD copies differ", m.name);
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
  // pinhole: the vectorised loop gives the bits of Eigen's (K^-1 [u, v, 1]).normalized() (FullPivLU
  // inverse, as the K path always computed), in both copies, far beyond the image as well.
  {
    const Camera cam = Camera::make("pinhole", 812.5, 790.25, 640.1, 355.7, 1.5, {});
    const Eigen::Matrix3d Kinv = Eigen::FullPivLU<Eigen::Matrix3d>(cam.K()).inverse();
    const int np = 1031;  // chunks of 64 and a ragged tail
    std::vector<double> px(2 * np), a(3 * np), b(3 * np);
    for (int i = 0; i < np; ++i) {
      px[2 * i] = -1e4 + 2e4 * U(rng);
      px[2 * i + 1] = -1e4 + 2e4 * U(rng);
    }
    const int prev = sospnp::detail::set_camera_simd_mode(0);
    cam.pixels_to_bearings(px.data(), np, a.data());
    sospnp::detail::set_camera_simd_mode(1);
    cam.pixels_to_bearings(px.data(), np, b.data());
    sospnp::detail::set_camera_simd_mode(prev);
    int differ = 0;
    for (int i = 0; i < np; ++i) {
      const Eigen::Vector3d ref = (Kinv * Eigen::Vector3d(px[2 * i], px[2 * i + 1], 1.0)).normalized();
      differ += !(ref == Eigen::Map<const Eigen::Vector3d>(a.data() + 3 * i)) ||
                !(ref == Eigen::Map<const Eigen::Vector3d>(b.data() + 3 * i));
    }
    CHECK(differ == 0, "pinhole: %d of %d bearings differ from Eigen's normalized()", differ, np);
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
