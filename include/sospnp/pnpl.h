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

#include "sospnp/errors.h"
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

// The unit normals n_j = normalize(b_2j x b_2j+1) of the planes through the camera centre and
// two bearings of each image segment (3 x 2m -> 3 x m). Throws InvalidInput naming `name` when
// the two bearings of a segment are parallel (its end pixels coincide).
Eigen::Matrix3Xd line_normals(const Eigen::Ref<const Eigen::Matrix3Xd>& end_bearings,
                              const char* name = "lines2d");

}  // namespace sospnp
