// Points and lines: certified PnPL (docs/lines.md).
//
// The cost adds to Eq. (1)'s points one plane residual per point of a 3D line:
//
//   E(R, t) = sum_i w_i |(I - u_i u_i^T)(R X_i + t)|^2 + sum_j v_j sum_{k=1,2} (n_j^T (R P_jk + t))^2,
//
// n_j the unit normal of the plane through the camera centre and image line j (camera frame;
// line_normals below makes it from two bearings of the image segment), P_j1, P_j2 two points of
// 3D line j. It is minimised globally and certified as solve_pnp's: the result's fields mean what
// they mean there, except that "in front" counts the points (u_i^T (R X_i + t) > 0) and the
// lines' points (z > 0 in the camera frame) together: n_points = n + 2m.
#pragma once

#include <Eigen/Core>

#include "sospnp/camera.h"
#include "sospnp/errors.h"
#include "sospnp/ransac.h"
#include "sospnp/refine.h"
#include "sospnp/types.h"

namespace sospnp {

// points3d, bearings: 3 x n (n may be 0); lines3d: 3 x 2m (line j: columns 2j, 2j + 1, distinct);
// line_normals: 3 x m (any non-zero length); weights: n, line_weights: m (>= 0, or empty for all
// ones). Lines that leave the pose free (fewer than three blocks, n + m < 3; with no point: all
// lines parallel or all through one point; sum of the projectors singular) give
// Status::kDegenerate. Without lines the result is solve_pnp's.
PnPResult solve_pnpl(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& line_normals,
                     const Eigen::Ref<const Eigen::VectorXd>& weights,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights,
                     const SolveOptions& options = SolveOptions());

// With a gravity prior (docs/gravity.md): E(R, t) + gravity.weight |R g_w - g_c|^2. With weight
// > 0, two blocks (n + m >= 2: two points, or a point and a line) can fix the pose; the other
// rules of degeneracy stay (two lines alone leave t along n_1 x n_2 free: sum Q singular).
PnPResult solve_pnpl(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& line_normals,
                     const Eigen::Ref<const Eigen::VectorXd>& weights,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, const GravityPrior& gravity,
                     const SolveOptions& options = SolveOptions());

// The unit normals n_j = normalize(b_2j x b_2j+1) of the planes through the camera centre and
// two bearings of each image segment (3 x 2m -> 3 x m). Throws InvalidInput naming `name` when
// the two bearings of a segment are parallel (its end pixels coincide).
Eigen::Matrix3Xd line_normals(const Eigen::Ref<const Eigen::Matrix3Xd>& end_bearings,
                              const char* name = "lines2d");

// Levenberg-Marquardt on reprojection error (docs/lines.md, estimation/line_refine.h): the
// points' pixel error (observations d x n through `camera`) and per line the distances of the two
// end pixels of its segment (line_observations d x 2m) to the projection of the 3D line
// (lines3d 3 x 2m: two points each), PoseLib's residual, with refine_pose_lm's loss, weights (n,
// and line_weights m; empty: all ones) and result.
RefineResult refine_pnpl_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& line_observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                            const RefineOptions& options, const Eigen::Ref<const Eigen::VectorXd>& weights,
                            const Eigen::Ref<const Eigen::VectorXd>& line_weights);

// sigma^2 (J^T W J)^-1 of (w, t) at the pose over the residuals of refine_pnpl_lm.
Eigen::Matrix<double, 6, 6> pnpl_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& line_observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma,
                                            const Eigen::Ref<const Eigen::VectorXd>& weights,
                                            const Eigen::Ref<const Eigen::VectorXd>& line_weights);

// LO-RANSAC over points and lines (docs/lines.md): minimal samples of three items of any mix
// (P3P, P2P1L, P1P2L, P3L), MSAC on the points' reprojection error and the lines' endpoint
// distances (err^2 of a line: the mean of its two squared distances; pixels, radians for the
// bearing camera), every new best model re-solved by solve_pnpl on its inliers, the final
// certified solve, LM (options.refine_lm), and the success rule of estimate_pose_ransac counted
// over points and lines together. Result inliers: the n points, then the m lines.
RansacResult estimate_pnpl_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                  const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& line_observations,
                                  const Camera& camera, const RansacOptions& options = RansacOptions());

}  // namespace sospnp
