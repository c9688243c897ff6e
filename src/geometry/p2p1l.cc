// P2P1L: the pose from two points and one line (Ramalingam, Bouaziz, Sturm, "Pose estimation
// using both points and lines for geo-localization", ICRA 2011). A point X_i seen along the
// bearing u_i lies on its ray, i.e. in two planes through the camera centre containing u_i, with
// unit normals a_i, b_i orthogonal to u_i; a 3D line with two points P_1, P_2 lies in its
// interpretation plane (unit normal n):
//
//   a_i^T (R X_i + t) = b_i^T (R X_i + t) = 0 (i = 1, 2),   n^T (R P_k + t) = 0 (k = 1, 2):
//
// six equations, solved by the plane-constraint core (geometry/plane_constraints.cc; the paper
// reduces them to a quartic in a chosen frame, we solve the same system by its action matrix:
// the real poses are the same, up to 4). The rays are lines, not half-lines: a pose with a point
// behind the camera is returned too (the caller drops it). Assumes: distinct points, the line
// not through both rays' plane degenerately (the normals span 3D).
#include "geometry/plane_constraints.h"
#include "sospnp/minimal_pnpl.h"

namespace sospnp {

using detail::PlaneNormals;
using detail::PlanePoints;

std::vector<Pose> p2p1l(const Eigen::Matrix<double, 3, 2>& X, const Eigen::Matrix<double, 3, 2>& U,
                        const Eigen::Matrix<double, 3, 2>& L, const Eigen::Vector3d& n) {
  PlaneNormals nk;
  PlanePoints P;
  for (int i = 0; i < 2; ++i) {
    nk.middleCols<2>(2 * i) = detail::point_plane_normals(U.col(i));
    P.col(2 * i) = P.col(2 * i + 1) = X.col(i);
  }
  nk.col(4) = nk.col(5) = n;
  P.rightCols<2>() = L;
  return detail::solve_plane_constraints(nk, P);
}

}  // namespace sospnp
