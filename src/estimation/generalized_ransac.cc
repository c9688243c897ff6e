// The rig's LO-RANSAC front door: its checks, then the one LO-RANSAC loop
// (estimation/ransac.h) over the rig estimator (gP3P models, residuals in each observation's
// own camera: estimation/estimators.h).
#include <string>

#include "estimation/estimators.h"
#include "estimation/ransac.h"
#include "sospnp/errors.h"
#include "sospnp/rig.h"

namespace sospnp {

RansacResult estimate_generalized_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                              const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                              const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                              const Rig& rig, const RansacOptions& opt) {
  rig.validate();
  const Eigen::Index n = points3d.cols();
  if (n < 3) throw InvalidInput("points3d: need at least 3 points, got " + std::to_string(n));
  if (observations.cols() != n)
    throw InvalidInput("points2d: expected " + std::to_string(n) + " observations, got " +
                       std::to_string(observations.cols()));
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  detail::check_ransac_options(opt);
  const detail::RigEstimator est(points3d, observations, camera_index, rig);
  return detail::lo_ransac(est, opt);
}

}  // namespace sospnp
