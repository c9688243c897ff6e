// The minimal solvers of points and lines (P3P is sospnp/p3p.h): three items of any mix fix the
// pose up to finitely many solutions. Each returns every real pose (R, t), x_cam = R X + t, of
// its six plane equations (docs/lines.md, "Minimal solvers"): a point's ray is a line, not a
// half-line, so poses with a point behind the camera are returned too (the caller drops them).
// Bearings and normals of any non-zero length; a line is two distinct 3D points of it and the
// normal of its interpretation plane (through the camera centre and the image line).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "sospnp/types.h"

namespace sospnp {

// Three 3D lines (line j: columns 2j, 2j + 1 of L) and their plane normals (columns of N): up to 8.
std::vector<Pose> p3l(const Eigen::Matrix<double, 3, 6>& L, const Eigen::Matrix3d& N);

// Two points (columns of X) with bearings (columns of U), one line (two points L, normal n): up to 4.
std::vector<Pose> p2p1l(const Eigen::Matrix<double, 3, 2>& X, const Eigen::Matrix<double, 3, 2>& U,
                        const Eigen::Matrix<double, 3, 2>& L, const Eigen::Vector3d& n);

// One point X with bearing u, two lines (line j: columns 2j, 2j + 1 of L; normals: columns of N).
std::vector<Pose> p1p2l(const Eigen::Vector3d& X, const Eigen::Vector3d& u,
                        const Eigen::Matrix<double, 3, 4>& L, const Eigen::Matrix<double, 3, 2>& N);

}  // namespace sospnp
