// The one-camera front door of the LM (estimation/lm.h, docs/refinement.md): the input checks,
// then the projection block of one camera; reprojection RMS, the pose covariance, and the rotation
// helpers shared by the robust code.
#include "sospnp/refine.h"

#include <vector>

#include "estimation/lm.h"
#include "sos/gram.h"
#include "sospnp/errors.h"

namespace sospnp {

namespace {

void check_problem(const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Ref<const Eigen::MatrixXd>& obs,
                   const Camera& cam) {
  if (X.cols() != obs.cols())
    throw InvalidInput("points2d: expected " + std::to_string(X.cols()) + " observations, got " +
                       std::to_string(obs.cols()));
  if (obs.rows() != cam.observation_dim())
    throw InvalidInput(cam.is_bearing() ? "points2d: the bearing camera takes (n, 3) bearings"
                                        : "points2d: expected (n, 2) pixels");
  if (!X.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!obs.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
}

const Eigen::VectorXd kNoWeights;

}  // namespace

Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double th = w.norm();
  const Eigen::Matrix3d W = lm::skew(w);
  if (th < 1e-8) return Eigen::Matrix3d::Identity() + W + 0.5 * W * W;
  return Eigen::Matrix3d::Identity() + (std::sin(th) / th) * W + ((1 - std::cos(th)) / (th * th)) * W * W;
}

Eigen::Vector4d rotation_to_quat(const Eigen::Matrix3d& R) { return detail::rotation_to_quaternion(R); }

std::string refine_status_name(RefineStatus s) {
  switch (s) {
    case RefineStatus::kConverged: return "converged";
    case RefineStatus::kMaxIterations: return "max_iterations";
    case RefineStatus::kNothingToRefine: return "nothing_to_refine";
  }
  return "converged";
}

double reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                        const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  check_problem(points3d, observations, camera);
  const lm::ProjectionBlock b(points3d, observations, &camera, nullptr, nullptr, kNoWeights);
  std::vector<unsigned char> mask(points3d.cols());
  return lm::rms_all(b, R, t, mask.data());
}

RefineResult refine_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0, const RefineOptions& opt,
                            const Eigen::Ref<const Eigen::VectorXd>& weights) {
  check_problem(points3d, observations, camera);
  lm::check_weights(weights, points3d.cols());
  const lm::ProjectionBlock b(points3d, observations, &camera, nullptr, nullptr, weights);
  std::vector<unsigned char> masks(2 * points3d.cols());
  return lm::refine(b, R0, t0, opt, masks.data(), masks.data() + points3d.cols());
}

RefineResult refine_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0, const RefineOptions& opt) {
  return refine_pose_lm(points3d, observations, camera, R0, t0, opt, kNoWeights);
}

Eigen::Matrix<double, 6, 6> pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma,
                                            const Eigen::Ref<const Eigen::VectorXd>& weights) {
  check_problem(points3d, observations, camera);
  lm::check_weights(weights, points3d.cols());
  const lm::ProjectionBlock b(points3d, observations, &camera, nullptr, nullptr, weights);
  std::vector<unsigned char> mask(points3d.cols());
  return lm::covariance(b, R, t, sigma, mask.data());
}

Eigen::Matrix<double, 6, 6> pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma) {
  return pose_covariance(points3d, observations, camera, R, t, sigma, kNoWeights);
}

}  // namespace sospnp
