// The rig front door of the LM (estimation/lm.h, docs/refinement.md): the rig's checks, then the
// projection block over its cameras. Pose rig_from_world, R = exp([w]x) R0, t = t0 + dt;
// observation i in camera k: P = R_k (R X_i + t) + t_k, each in its own camera's valid domain.
#include <vector>

#include "estimation/lm.h"
#include "sospnp/errors.h"
#include "sospnp/rig.h"

namespace sospnp {

namespace {

void check_problem(const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Ref<const Eigen::MatrixXd>& obs,
                   const Eigen::Ref<const Eigen::VectorXi>& k, const Rig& rig) {
  rig.validate();
  if (X.cols() != obs.cols())
    throw InvalidInput("points2d: expected " + std::to_string(X.cols()) + " observations, got " +
                       std::to_string(obs.cols()));
  rig.check_observations(obs, k);
  if (!X.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!obs.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
}

const Eigen::VectorXd kNoWeights;

lm::ProjectionBlock block(const Eigen::Ref<const Eigen::Matrix3Xd>& X,
                          const Eigen::Ref<const Eigen::MatrixXd>& obs,
                          const Eigen::Ref<const Eigen::VectorXi>& k, const Rig& rig,
                          const Eigen::Ref<const Eigen::VectorXd>& w) {
  return lm::ProjectionBlock(X, obs, rig.cameras.data(), rig.cam_from_rig.data(), k.data(), w);
}

}  // namespace

double generalized_reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                    const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                    const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                    const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  check_problem(points3d, observations, camera_index, rig);
  std::vector<unsigned char> mask(points3d.cols());
  return lm::rms_all(block(points3d, observations, camera_index, rig, kNoWeights), R, t, mask.data());
}

RefineResult refine_generalized_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                        const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                                        const RefineOptions& opt,
                                        const Eigen::Ref<const Eigen::VectorXd>& weights) {
  check_problem(points3d, observations, camera_index, rig);
  lm::check_weights(weights, points3d.cols());
  std::vector<unsigned char> masks(2 * points3d.cols());
  return lm::refine(block(points3d, observations, camera_index, rig, weights), R0, t0, opt, masks.data(),
                    masks.data() + points3d.cols());
}

RefineResult refine_generalized_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                        const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                                        const RefineOptions& opt) {
  return refine_generalized_pose_lm(points3d, observations, camera_index, rig, R0, t0, opt, kNoWeights);
}

Eigen::Matrix<double, 6, 6> generalized_pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                                        const Rig& rig, const Eigen::Matrix3d& R,
                                                        const Eigen::Vector3d& t, double sigma,
                                                        const Eigen::Ref<const Eigen::VectorXd>& weights) {
  check_problem(points3d, observations, camera_index, rig);
  lm::check_weights(weights, points3d.cols());
  std::vector<unsigned char> mask(points3d.cols());
  return lm::covariance(block(points3d, observations, camera_index, rig, weights), R, t, sigma, mask.data());
}

Eigen::Matrix<double, 6, 6> generalized_pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                                        const Rig& rig, const Eigen::Matrix3d& R,
                                                        const Eigen::Vector3d& t, double sigma) {
  return generalized_pose_covariance(points3d, observations, camera_index, rig, R, t, sigma, kNoWeights);
}

}  // namespace sospnp
