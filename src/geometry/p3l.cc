// P3L: the pose from three 3D lines and their images (Chen, "Pose determination from
// line-to-plane correspondences: existence condition and closed-form solutions", IEEE TPAMI 13(6),
// 1991; the ICCV 1990 paper of the same title). Each image line j back-projects to its
// interpretation plane through the camera centre, with unit normal n_j (camera frame); the 3D
// line lies in it, so two of its points P_j1, P_j2 give
//
//   n_j^T (R P_j1 + t) = 0,   n_j^T (R P_j2 + t) = 0,   j = 1, 2, 3:
//
// six equations, up to 8 poses (Chen's octic), solved by the plane-constraint core
// (geometry/plane_constraints.cc) rather than Chen's closed form. Assumes: the three normals
// span 3D (not all lines through one point of the image or parallel in space), distinct points
// on each line. Whether a line lies in front of the camera is not checked.
#include "geometry/plane_constraints.h"
#include "sospnp/minimal_pnpl.h"

namespace sospnp {

using detail::PlaneNormals;
using detail::PlanePoints;

std::vector<Pose> p3l(const Eigen::Matrix<double, 3, 6>& L, const Eigen::Matrix3d& N) {
  PlaneNormals n;
  for (int j = 0; j < 3; ++j) n.col(2 * j) = n.col(2 * j + 1) = N.col(j);
  return detail::solve_plane_constraints(n, L);
}

}  // namespace sospnp
