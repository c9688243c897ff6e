// P1P2L: the pose from one point and two lines (Ramalingam, Bouaziz, Sturm, "Pose estimation
// using both points and lines for geo-localization", ICRA 2011). The point X seen along the
// bearing u lies in two planes through the camera centre containing u (unit normals a, b
// orthogonal to u); 3D line j with points P_j1, P_j2 lies in its interpretation plane (normal n_j):
//
//   a^T (R X + t) = b^T (R X + t) = 0,   n_j^T (R P_jk + t) = 0 (j, k = 1, 2):
//
// six equations, solved by the plane-constraint core (geometry/plane_constraints.cc; the paper
// reduces them to a quartic, we solve the same system by its action matrix: up to 4 real
// poses). The ray is a line, not a half-line: a pose with the point behind the camera is
// returned too (the caller drops it). Assumes: the normals span 3D, distinct points on each line.
#include "geometry/plane_constraints.h"
#include "sospnp/minimal_pnpl.h"

namespace sospnp {

using detail::PlaneNormals;
using detail::PlanePoints;

std::vector<Pose> p1p2l(const Eigen::Vector3d& X, const Eigen::Vector3d& u,
                        const Eigen::Matrix<double, 3, 4>& L, const Eigen::Matrix<double, 3, 2>& N) {
  PlaneNormals nk;
  PlanePoints P;
  nk.leftCols<2>() = detail::point_plane_normals(u);
  P.col(0) = P.col(1) = X;
  for (int j = 0; j < 2; ++j) nk.col(2 + 2 * j) = nk.col(3 + 2 * j) = N.col(j);
  P.rightCols<4>() = L;
  return detail::solve_plane_constraints(nk, P);
}

}  // namespace sospnp
