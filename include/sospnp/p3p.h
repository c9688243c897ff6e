// P3P, the minimal solver of the central camera.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sospnp/types.h"

namespace sospnp {

// All poses (up to 4) with lambda_i u_i = R X_i + t, lambda_i > 0, for three world points
// (columns of X) and three bearings (columns of U, any non-zero length). Our own derivation in
// the manner of Lambda Twist (Persson & Nordberg, ECCV 2018): the two homogeneous conics in the
// depths, a degenerate member of their pencil (a real cubic root) split into two lines, the
// depths on each line, Gauss-Newton polish of the depths, then the rigid alignment.
std::vector<Pose> p3p(const Eigen::Matrix3d& X, const Eigen::Matrix3d& U);

}  // namespace sospnp
