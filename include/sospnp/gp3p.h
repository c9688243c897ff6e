// gP3P, the minimal solver of the generalized (multi-camera, non-central) camera.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sospnp/types.h"

namespace sospnp {

// All poses (up to 8) with C_i + lambda_i U_i = R X_i + t, lambda_i > 0 (x_rig = R X + t), for
// three world points (columns of X) and three rays with origins (columns of C, rig frame) and
// bearings (columns of U, any non-zero length). Our own derivation: the unknown depths along
// the rays satisfy the three pairwise-distance equations |C_i + l_i U_i - C_j - l_j U_j|^2 =
// |X_i - X_j|^2 (three quadrics, Bezout: 8 solutions; Nister & Stewenius, "A minimal solution
// to the generalised 3-point pose problem", JMIV 2007, solve the same system); hiding l_1, two
// resultants give an octic in l_1 whose real roots are the eigenvalues of its companion matrix;
// l_2, l_3 follow from one quadratic and one linear equation, all three are polished by Newton
// on the three equations, and the pose by rigid alignment (Kabsch). Empty for collinear points.
// With all C_i equal it solves P3P.
std::vector<Pose> gp3p(const Eigen::Matrix3d& X, const Eigen::Matrix3d& U, const Eigen::Matrix3d& C);

}  // namespace sospnp
