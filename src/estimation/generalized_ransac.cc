// The rig's LO-RANSAC front door: its checks, then the one LO-RANSAC loop
// (estimation/lo_ransac.h) over the rig estimator (gP3P models, residuals in each observation's
// own camera: estimation/estimators.h).
#include "estimation/estimators.h"
#include "estimation/lo_ransac.h"
#include "sospnp/errors.h"
#include "sospnp/rig.h"

namespace sospnp {

RansacResult estimate_generalized_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                              const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                              const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                              const Rig& rig, const RansacOptions& opt) {
  rig.validate();
  detail::check_ransac_input(points3d, observations.cols(), opt);
  const detail::RigEstimator est(points3d, observations, camera_index, rig);
  return detail::lo_ransac(est, opt);
}

}  // namespace sospnp
