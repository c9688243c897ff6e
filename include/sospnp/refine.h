// Levenberg-Marquardt refinement of a pose on reprojection error through a camera model, and
// the Gauss-Newton pose covariance (docs/refinement.md). One LM serves every geometry (one
// camera here, a rig in sospnp/rig.h): residual blocks, robust losses, per-point weights.
//
// Parametrisation: R = exp([w]x) R0 (rotation perturbation on the left, in the camera frame),
// t = t0 + dt; the 6-vector is (w, dt). Residual per point: project(R X + t) - x (pixels), or,
// for the bearing camera, the 2D coordinates of normalize(R X + t) in an orthonormal basis of
// the plane orthogonal to the observed bearing (about the angle, radians). Objective:
// sum_i w_i rho(|r_i|^2) over the points in the camera's valid domain (Camera::in_domain; for
// the bearing camera: in the observed ray's half-space). Points outside it are skipped, decided
// at every iteration at the current pose: a point that re-enters the domain at an accepted pose
// is used again from there on, and a step that would push a used point out is rejected (so the
// cost is always compared on one set of points; PoseLib instead drops such a point, which lowers
// its cost).
#pragma once

#include <Eigen/Core>
#include <string>

#include "sospnp/camera.h"

namespace sospnp {

enum class Loss { kNone, kHuber, kCauchy };

struct RefineOptions {
  Loss loss = Loss::kNone;
  double loss_scale = 1.0;  // pixels (radians for bearings)
  int max_iterations = 100;
  // Converged when |g| <= gradient_tolerance sqrt(trace(H) f) (g, H: the gradient and
  // Gauss-Newton matrix of the cost f), or when the next step has |dw| <= step_tolerance and
  // |dt| <= step_tolerance (1 + |t|) (it is not taken), or when no step lowers the cost.
  double gradient_tolerance = 1e-14;  // relative
  double step_tolerance = 1e-10;      // radians; relative for t
};

enum class RefineStatus {
  kConverged,        // a stopping rule of RefineOptions was met
  kMaxIterations,    // max_iterations ran out first
  kNothingToRefine,  // fewer than 3 points (of positive weight) in the domain at the start:
                     // the start pose is returned unchanged, iterations = 0
};

struct RefineResult {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);
  double initial_rms = 0.0;  // RMS error over the points in the domain at the start (inf if none)
  double rms = 0.0;          // RMS error over the points used at the result (n_used; inf if none)
  int iterations = 0;
  bool converged = false;  // status == kConverged
  RefineStatus status = RefineStatus::kConverged;
  int n_used = 0;     // points in the domain at the result (their residuals form the cost)
  int n_skipped = 0;  // the other points: outside the domain at the result
  double cost = 0.0;  // sum_i w_i rho(|r_i|^2) over the used points at the result
};

std::string refine_status_name(RefineStatus s);  // "converged", "max_iterations", "nothing_to_refine"

RefineResult refine_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                            const RefineOptions& options = RefineOptions());
// The same with per-point weights w_i >= 0 (n entries, finite; e.g. inverse variances): point i
// counts as w_i copies of itself. Throws InvalidInput naming `weights` otherwise.
RefineResult refine_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                            const RefineOptions& options, const Eigen::Ref<const Eigen::VectorXd>& weights);

// RMS reprojection error over all points (pixels; for the bearing camera the tangent-plane
// residual, ~radians); infinite if any point is outside the camera's valid domain.
double reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                        const Eigen::Matrix3d& R, const Eigen::Vector3d& t);

// 6x6 covariance of (w, t) (w: rotation tangent vector, left perturbation as above) from the
// Gauss-Newton normal equations over the points in the domain: sigma^2 (J^T J)^-1, for
// isotropic pixel noise sigma (infinite entries if J^T J is singular).
Eigen::Matrix<double, 6, 6> pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma);
// With weights: sigma^2 (J^T W J)^-1, point i's noise sigma / sqrt(w_i).
Eigen::Matrix<double, 6, 6> pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma,
                                            const Eigen::Ref<const Eigen::VectorXd>& weights);

// Rotation helpers shared by the robust code (w, x, y, z).
Eigen::Vector4d rotation_to_quat(const Eigen::Matrix3d& R);
Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w);

}  // namespace sospnp
