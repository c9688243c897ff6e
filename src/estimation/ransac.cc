// The central LO-RANSAC front door, estimate_pose_ransac: its checks, then the one LO-RANSAC loop
// (estimation/lo_ransac.h) over the central estimator (P3P models, residuals through the
// camera model: estimation/estimators.h). The rig's: generalized_ransac.cc.
#include "sospnp/ransac.h"

#include "estimation/estimators.h"
#include "estimation/lo_ransac.h"
#include "sospnp/errors.h"

namespace sospnp {

RansacResult estimate_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                                  const RansacOptions& opt) {
  camera.validate();
  detail::check_ransac_input(points3d, observations.cols(), opt);
  const detail::CentralEstimator est(points3d, observations, camera);
  return detail::lo_ransac(est, opt);
}

}  // namespace sospnp
