// The core of the minimal solvers of points and lines (sospnp/minimal_pnpl.h: P3L, P2P1L,
// P1P2L): every item gives two plane constraints
//
//   n_k^T (R P_k + t) = 0,   k = 1..6,
//
// a point X with bearing u two unit normals orthogonal to u (P_k = X twice), a 3D line two
// points P_j1, P_j2 with the normal n_j of its interpretation plane (the plane through the
// camera centre and the image line). Six equations in (R, t): up to 8 poses (docs/lines.md).
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "sospnp/types.h"

namespace sospnp::detail {

using PlaneNormals = Eigen::Matrix<double, 3, 6>;  // n_k (any non-zero length)
using PlanePoints = Eigen::Matrix<double, 3, 6>;   // P_k (world frame)

// Every real pose (R, t) with n_k^T (R P_k + t) = 0 for k = 1..6 (up to 8), to rounding; empty
// when the normals do not span 3D (t undetermined) or the points coincide. A point's sign (in
// front of the camera or behind it) is not checked: the caller drops what its data rule out.
std::vector<Pose> solve_plane_constraints(const PlaneNormals& normals, const PlanePoints& points);

// Up to 8 real roots (with multiplicity, for clusters narrower than rounding).
struct OcticRoots {
  double z[8];
  int n = 0;
  void add(double x) {
    if (n < 8) z[n++] = x;
  }
};

// The real roots of the monic octic sum_k p[k] z^k (p[8] = 1), isolated by Sturm counts and
// refined by bisection and Newton; false when the counts are not consistent (rounding).
bool octic_real_roots(const std::array<double, 9>& p, OcticRoots& roots);

// The two unit normals (columns) of the planes through the ray of the bearing u (non-zero).
Eigen::Matrix<double, 3, 2> point_plane_normals(const Eigen::Vector3d& u);

}  // namespace sospnp::detail
