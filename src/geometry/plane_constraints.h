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

// The minimal solvers' rare branches (P3L's frame turn, each hand-over to the generic core),
// for the tests only: a branch sets its bit on its own rare path (the common path touches
// nothing), the test hook _core._minimal_pnpl clears the bits before its call and
// _core._minimal_pnpl_branches reads them (python/bindings/pnpl.cc). Thread-local.
enum MinimalBranch : unsigned {
  kP3lFrameTurn = 1u << 0,    // octic's root at tau = infinity: the world frame turned
  kP3lNoFrame = 1u << 1,      // ... in both frames: generic core
  kP3lRoots = 1u << 2,        // octic's roots not isolated or odd in count: generic core
  kP2p1lSetup = 1u << 3,      // a ray in the plane (or a zero length): generic core
  kP2p1lForm = 1u << 4,       // the quadratic form in psi vanishes: generic core
  kP2p1lRoot = 1u << 5,       // a root fails its check: generic core
  kP1p2lPointRay = 1u << 6,   // the ray in a plane and the point on the other line: generic
  kP1p2lSamePlane = 1u << 7,  // the two interpretation planes coincide: generic core
  kP1p2lNotFinite = 1u << 8,  // the frame's vectors overflow: generic core
  kP1p2lInfinity = 1u << 9,   // the binary quartic's roots at 0 and infinity: generic core
  kP1p2lRoot = 1u << 10,      // a root fails its check: generic core
  kP3lSharedBeta = 1u << 11,  // (with kP3lRoots) two poses share beta: M_2 v || M_3 v
  kP2p1lEmpty = 1u << 12,     // no root direction used (coefficients not finite): generic
  kMinimalBranchCount = 13
};
unsigned& minimal_branches();
inline void note_minimal_branch(MinimalBranch b) { minimal_branches() |= b; }

}  // namespace sospnp::detail
