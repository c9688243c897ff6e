// The object-space cost of points and lines seen by a camera rig (docs/lines.md, "Rigs"):
//
//   E(R, t) = sum_i w_i || Q_i (R X_i + t - c_i) ||^2 + sum_j v_j sum_{k=1,2} (n_j^T (R P_jk + t - d_j))^2,
//
// x_rig = R X + t; point i seen along the unit bearing u_i (rig frame) from the centre c_i of its
// camera (Q_i = I - u_i u_i^T); line j seen by the camera of centre d_j, n_j the unit normal of
// its image plane rotated into the rig frame (n_j = R_k^T n_cam for cam_from_rig (R_k, t_k), so
// n_cam^T (R_k x_rig + t_k) = n_j^T (x_rig - d_j), d_j = -R_k^T t_k). Every block is a projector
// times (R X + t - origin): the rig's points' (geometry/generalized_cost.h) and a rank-one one
// per line point. t is eliminated exactly as for the rig's points, t(R) = -A r + t0, and
// E(R, t(R)) = [r; 1]^T [[P, b], [b^T, k]] [r; 1], the generalized quartic with the lines'
// moments (geometry/line_cost.h) in P and their origins' sums in t0, b and k.
//
// Normalisation: the points' and the lines' shift and weight scale of line_cost.h; the origins
// shifted by that of the first point that counts (else the first line's). Assumes: values and
// counts checked by the caller (src/solve_generalized_pnpl.cc), normals of any non-zero length.
#pragma once

#include <Eigen/Core>

#include "geometry/generalized_cost.h"

namespace sospnp::detail {

// lines3d: 3 x 2m; normals, line_origins: 3 x m (rig frame); weights: n or empty, line_weights: m
// or empty. Never `central` (with every origin equal b = 0 and k = 0 to rounding).
GeneralizedCost build_generalized_point_line_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                                  const Eigen::Ref<const Eigen::VectorXd>& weights,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& line_origins,
                                                  const Eigen::Ref<const Eigen::VectorXd>& line_weights);

// The lines' share of E evaluated directly at (R, t); the line points in front of their camera
// (axes_j^T (R P_jk + t - d_j) > 0, axes: the optical axes in the rig frame, 3 x m) counted into
// *positive_depths when asked.
double generalized_line_eq1_cost(const GeneralizedCost& gc, const Eigen::Matrix3d& R,
                                 const Eigen::Vector3d& t, const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& line_origins,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& axes,
                                 const Eigen::Ref<const Eigen::VectorXd>& line_weights,
                                 int* positive_depths = nullptr);

}  // namespace sospnp::detail
