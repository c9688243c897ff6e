// Camera rigs (multi-camera systems): cameras with their poses in the rig frame, pixels to rays,
// and the robust and refined rig pose built on the generalized front door (sospnp/generalized.h).
//
// Conventions (PoseLib's CameraRig and pycolmap's Rig, stated once here):
//   * camera k's pose in the rig is cam_from_rig[k]: x_cam = R_k x_rig + t_k;
//   * the rig's pose is rig_from_world: x_rig = R X + t, so x_cam = R_k (R X + t) + t_k;
//   * camera k's centre in the rig frame is c_k = -R_k^T t_k; observation i, seen by camera
//     camera_index[i], is the ray c_k + lambda R_k^T u_i (u_i its bearing in the camera frame);
//   * every camera frame is OpenCV's (x right, y down, z forward).
// A single camera with the identity pose is the central case: every result equals the central
// one (solve_pnp, estimate_pose_ransac, refine_pose_lm).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sospnp/camera.h"
#include "sospnp/ransac.h"
#include "sospnp/refine.h"
#include "sospnp/types.h"

namespace sospnp {

struct Rig {
  std::vector<Camera> cameras;
  std::vector<Pose> cam_from_rig;  // one per camera: x_cam = R x_rig + t

  // Sizes, finite values, each R a rotation (|R^T R - I| <= 1e-6, det > 0), each camera valid,
  // all cameras of one kind (pixel cameras, or all "bearing"). Throws InvalidInput naming it.
  void validate() const;
  int size() const { return static_cast<int>(cameras.size()); }
  // 2 (pixels) or 3 (bearing cameras).
  int observation_dim() const;
  Eigen::Vector3d centre(int k) const;  // c_k = -R_k^T t_k (rig frame)
  // camera_index: n entries in [0, size()). Throws InvalidInput for bad indices or sizes.
  void check_observations(const Eigen::Ref<const Eigen::MatrixXd>& observations,
                          const Eigen::Ref<const Eigen::VectorXi>& camera_index) const;
  // Observations (d x n: pixels, or bearings for bearing cameras) to rays in the rig frame:
  // origins (camera centres) and unit bearings. A pixel whose undistortion fails gives a NaN
  // bearing.
  void rays(const Eigen::Ref<const Eigen::MatrixXd>& observations,
            const Eigen::Ref<const Eigen::VectorXi>& camera_index, Eigen::Matrix3Xd& origins,
            Eigen::Matrix3Xd& bearings) const;
};

// Certified rig pose from pixels: rays through the rig, then solve_generalized_pnp.
PnPResult solve_rig_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                        const SolveOptions& options = SolveOptions());
// With a gravity prior in the rig frame (solve_generalized_pnp's, sospnp/generalized.h).
PnPResult solve_rig_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                        const GravityPrior& gravity, const SolveOptions& options = SolveOptions());

// LO-RANSAC over rays: gP3P hypotheses (sospnp/gp3p.h) from seeded minimal samples, MSAC on the
// reprojection error in each observation's camera (pixels; the angle in radians for bearing
// cameras), hypotheses putting a sampled point behind its camera rejected and points behind
// their camera never inliers, every new best hypothesis re-solved by the certified
// solve_generalized_pnp on its inliers, a final certified solve on all inliers, optional LM.
// The result's pose is rig_from_world.
RansacResult estimate_generalized_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                              const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                              const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                              const Rig& rig, const RansacOptions& options = RansacOptions());

// Levenberg-Marquardt on the rig's reprojection error from rig_from_world (R0, t0): the LM of
// refine_pose_lm (sospnp/refine.h: losses, weights, stopping, valid domains and skipping, each
// observation in its own camera's domain). Perturbation R = exp([w]x) R0 (w in the rig
// frame), t = t0 + dt; residuals as refine_pose_lm's, each in its own camera.
RefineResult refine_generalized_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                        const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                                        const RefineOptions& options = RefineOptions());
// The same with per-observation weights (as refine_pose_lm's).
RefineResult refine_generalized_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                        const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                                        const RefineOptions& options,
                                        const Eigen::Ref<const Eigen::VectorXd>& weights);

double generalized_reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                    const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                    const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                    const Eigen::Matrix3d& R, const Eigen::Vector3d& t);

// 6x6 covariance of (w, dt) (perturbation as above) from the Gauss-Newton normal equations,
// sigma^2 (J^T J)^-1 for isotropic observation noise sigma.
Eigen::Matrix<double, 6, 6> generalized_pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                                        const Rig& rig, const Eigen::Matrix3d& R,
                                                        const Eigen::Vector3d& t, double sigma);
Eigen::Matrix<double, 6, 6> generalized_pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                                        const Rig& rig, const Eigen::Matrix3d& R,
                                                        const Eigen::Vector3d& t, double sigma,
                                                        const Eigen::Ref<const Eigen::VectorXd>& weights);

}  // namespace sospnp
