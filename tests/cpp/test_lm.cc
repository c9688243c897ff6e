// The one LM (src/estimation/lm.h) from C++: Camera::project_many against project() and
// in_domain (bit for bit), the weighted overloads against duplicated points, a one-camera rig
// against the central front door, the skipped counts, and the nothing-to-refine status.
#include <Eigen/Dense>
#include <random>

#include "harness.h"
#include "sospnp/errors.h"
#include "sospnp/refine.h"
#include "sospnp/rig.h"

using namespace sospnp;

namespace {

struct Scene {
  Eigen::Matrix3Xd X;
  Eigen::Matrix2Xd px;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

Scene make(std::mt19937& rng, const Camera& cam, int n, int behind) {
  std::uniform_real_distribution<double> u(-1, 1), z(3, 9);
  std::normal_distribution<double> nd(0, 1);
  Scene s;
  s.R = detail::quaternion_to_rotation(Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)));
  s.t = Eigen::Vector3d(0.1 * nd(rng), 0.1 * nd(rng), 0.5);
  s.X.resize(3, n);
  s.px.resize(2, n);
  for (int i = 0; i < n; ++i) {
    const double d = z(rng);
    Eigen::Vector3d xc(0.5 * u(rng) * d, 0.4 * u(rng) * d, d);
    s.px.col(i) = cam.project(xc) + 0.5 * Eigen::Vector2d(nd(rng), nd(rng));
    if (i < behind) {
      xc.z() = -xc.z();
      s.px.col(i) = Eigen::Vector2d(300 * u(rng) + 640, 200 * u(rng) + 480);
    }
    s.X.col(i) = s.R.transpose() * (xc - s.t);
  }
  return s;
}

void test_project_many() {
  std::mt19937 rng(1);
  std::normal_distribution<double> nd(0, 1);
  const Camera cams[] = {Camera::make("pinhole", 800, 790, 640, 480),
                         Camera::make("opencv", 800, 790, 640, 480, 0, {-0.3, 0.1, 1e-3, -1e-3, 0.0}),
                         Camera::make("fisheye", 500, 500, 640, 480, 0, {0.05, -0.01, 0.002, -1e-4}),
                         Camera::make("thin_prism_fisheye", 500, 500, 640, 480, 0,
                                      {0.01, 0.0, 1e-4, 1e-4, 0.0, 0.0, 1e-4, -1e-4})};
  for (const Camera& cam : cams) {
    const int n = 300;
    Eigen::Matrix3Xd P(3, n);
    for (int i = 0; i < n; ++i) P.col(i) = Eigen::Vector3d(nd(rng), nd(rng), 2 * nd(rng));
    std::vector<double> px(2 * n), J(6 * n);
    std::vector<unsigned char> ok(n);
    cam.project_many(P.data(), n, px.data(), J.data(), ok.data());
    int same = 0, dom = 0;
    for (int i = 0; i < n; ++i) {
      const bool in = cam.in_domain(P.col(i));
      dom += in == (ok[i] != 0);
      dom -= in && !(P(2, i) > 0);  // every model's domain is in front (z > 0)
      if (!in) {
        same += std::isnan(px[2 * i]);
        continue;
      }
      Eigen::Matrix<double, 2, 3> Ji;
      const Eigen::Vector2d p = cam.project(P.col(i), &Ji);
      // scales: a pixel is f * x_d + c (the terms cancel near 0: |p| + |c| bounds them); a
      // Jacobian row, its largest entry
      bool eq = sospnp_test::same_bits_or_ulps(p[0], px[2 * i], std::abs(p[0]) + 640) &&
                sospnp_test::same_bits_or_ulps(p[1], px[2 * i + 1], std::abs(p[1]) + 480);
      if (!eq)
        std::printf("  %s point %d: pixel (%.17g, %.17g) vs (%.17g, %.17g)\n", cam.model_name().c_str(), i,
                    p[0], p[1], px[2 * i], px[2 * i + 1]);
      for (int r = 0; r < 2; ++r)
        for (int k = 0; k < 3; ++k)
          if (!sospnp_test::same_bits_or_ulps(Ji(r, k), J[6 * i + 3 * r + k],
                                              Ji.row(r).cwiseAbs().maxCoeff())) {
            std::printf("  %s point %d: J(%d,%d) %.17g vs %.17g\n", cam.model_name().c_str(), i, r, k,
                        Ji(r, k), J[6 * i + 3 * r + k]);
            eq = false;
          }
      same += eq;
    }
    CHECK(same == n, "%s: project_many equals project() (bit for bit on x86-64) on %d/%d points",
          cam.model_name().c_str(), same, n);
    CHECK(dom == n, "%s: project_many's mask is in_domain (z > 0) on %d/%d points", cam.model_name().c_str(),
          dom, n);
  }
  // opencv: beyond the fold of r_d = r (1 + k1 r^2) (r = 1 / sqrt(-3 k1)) is outside the domain
  const Camera folded = Camera::make("opencv", 800, 800, 0, 0, 0, {-0.3, 0, 0, 0});
  const double rf = 1 / std::sqrt(0.9);
  CHECK(folded.in_domain(Eigen::Vector3d(0.99 * rf, 0, 1)) &&
            !folded.in_domain(Eigen::Vector3d(1.01 * rf, 0, 1)),
        "opencv domain ends at the radial fold r = %.6f", rf);
}

void test_weights_skips_and_rig() {
  std::mt19937 rng(2);
  const Camera cam = Camera::make("opencv", 800, 790, 640, 480, 0, {-0.1, 0.02, 0, 0, 0});
  const Scene s = make(rng, cam, 30, 4);
  const RefineResult a = refine_pose_lm(s.X, s.px, cam, s.R, s.t);
  int behind = 0;
  for (int i = 0; i < 30; ++i) behind += (a.R * s.X.col(i) + a.t).z() <= 0;
  CHECK(a.status == RefineStatus::kConverged && a.n_skipped == behind && behind == 4 && a.n_used == 26,
        "skipped %d (direct count %d), used %d", a.n_skipped, behind, a.n_used);
  // weight 2 == the point twice
  Eigen::VectorXd w = Eigen::VectorXd::Ones(30);
  w[7] = 2;
  Eigen::Matrix3Xd X2(3, 31);
  Eigen::Matrix2Xd x2(2, 31);
  X2 << s.X, s.X.col(7);
  x2 << s.px, s.px.col(7);
  const RefineResult b = refine_pose_lm(s.X, s.px, cam, s.R, s.t, RefineOptions(), w);
  const RefineResult c = refine_pose_lm(X2, x2, cam, s.R, s.t);
  CHECK((b.R - c.R).norm() < 1e-12 && (b.t - c.t).norm() < 1e-12, "weights = duplicates: |dR| %.2e",
        (b.R - c.R).norm());
  // a one-camera rig with the identity pose is the central problem
  Rig rig;
  rig.cameras = {cam};
  rig.cam_from_rig = {Pose()};
  const Eigen::VectorXi k = Eigen::VectorXi::Zero(30);
  const RefineResult r = refine_generalized_pose_lm(s.X, s.px, k, rig, s.R, s.t);
  CHECK((r.R - a.R).norm() < 1e-13 && (r.t - a.t).norm() < 1e-13 && r.n_skipped == a.n_skipped,
        "one-camera rig = central: |dR| %.2e", (r.R - a.R).norm());
  // nothing to refine: every point behind
  const Scene all = make(rng, cam, 10, 10);
  const RefineResult z = refine_pose_lm(all.X, all.px, cam, all.R, all.t);
  CHECK(z.status == RefineStatus::kNothingToRefine && z.iterations == 0 && z.n_used == 0 && z.R == all.R &&
            z.t == all.t && refine_status_name(z.status) == "nothing_to_refine",
        "nothing to refine: status %s", refine_status_name(z.status).c_str());
  bool threw = false;
  try {
    w[0] = -1;
    refine_pose_lm(s.X, s.px, cam, s.R, s.t, RefineOptions(), w);
  } catch (const InvalidInput&) { threw = true; }
  CHECK(threw, "negative weight rejected");
}

}  // namespace

int main() {
  test_project_many();
  test_weights_skips_and_rig();
  return sospnp_test::report();
}
