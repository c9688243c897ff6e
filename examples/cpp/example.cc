// Solve a small synthetic PnP problem with the sospnp C++ API and print the certificate.
#include <sospnp/sospnp.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>

int main() {
  // A ground-truth pose (world to camera) and 8 points in front of the camera.
  const Eigen::Matrix3d R_true =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d t_true(0.1, -0.2, 1.0);
  Eigen::Matrix3Xd X(3, 8);
  Eigen::Matrix2Xd x(2, 8);
  const Eigen::Matrix3d K = (Eigen::Matrix3d() << 800, 0, 320, 0, 800, 240, 0, 0, 1).finished();
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d xc(std::sin(1.3 * i), std::cos(0.7 * i), 5.0 + 0.5 * std::sin(2.1 * i));
    X.col(i) = R_true.transpose() * (xc - t_true);
    const Eigen::Vector3d p = K * xc;
    x.col(i) = p.head<2>() / p.z();
  }
  const sospnp::PnPResult r = sospnp::solve_pnp_pixels(X, x, K);
  std::printf("status %s, certified %d, cost %.3g, lower bound %.3g, gap %.3g\n",
              sospnp::status_name(r.status), int(r.certified), r.cost, r.lower_bound, r.gap);
  std::printf("rotation error %.3g, translation error %.3g\n", (r.R - R_true).norm(), (r.t - t_true).norm());
  const bool ok = r.certified && (r.R - R_true).norm() < 1e-8 && (r.t - t_true).norm() < 1e-8;
  return ok ? 0 : 1;
}
