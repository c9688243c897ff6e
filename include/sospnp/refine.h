// Levenberg-Marquardt refinement of a pose on reprojection error through a camera model, and
// the Gauss-Newton pose covariance.
//
// Parametrisation: R = exp([w]x) R0 (rotation perturbation on the left, in the camera frame),
// t = t0 + dt; the 6-vector is (w, dt). Residual per point: project(R X + t) - x (pixels), or,
// for the bearing camera, the 2D coordinates of normalize(R X + t) in an orthonormal basis of
// the plane orthogonal to the observed bearing (about the angle, radians).
#pragma once

#include <Eigen/Core>

#include "sospnp/camera.h"

namespace sospnp {

enum class Loss { kNone, kHuber, kCauchy };

struct RefineOptions {
  Loss loss = Loss::kNone;
  double loss_scale = 1.0;  // pixels (radians for bearings)
  int max_iterations = 100;
  double gradient_tolerance = 1e-14;  // relative
  double step_tolerance = 1e-15;      // relative
};

struct RefineResult {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);
  double initial_rms = 0.0;  // RMS reprojection error at the start
  double rms = 0.0;          // RMS reprojection error at the result (all given points)
  int iterations = 0;
  bool converged = false;
};

RefineResult refine_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                            const RefineOptions& options = RefineOptions());

// RMS reprojection error (pixels; for the bearing camera the tangent-plane residual, ~radians).
double reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                        const Eigen::Matrix3d& R, const Eigen::Vector3d& t);

// 6x6 covariance of (w, t) (w: rotation tangent vector, left perturbation as above) from the
// Gauss-Newton normal equations: sigma^2 (J^T J)^-1, for isotropic pixel noise sigma.
Eigen::Matrix<double, 6, 6> pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma);

// Rotation helpers shared by the robust code (w, x, y, z).
Eigen::Vector4d rotation_to_quat(const Eigen::Matrix3d& R);
Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w);

}  // namespace sospnp
