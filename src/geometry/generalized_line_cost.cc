#include "geometry/generalized_line_cost.h"

#include "geometry/line_cost.h"

// The points go through build_cost's pass with the rig's sums (RayOrigins); the lines (tens per
// image) are added one at a time: their moments (line_cost.h) before t is eliminated, their
// origins' share of RayOrigins::sums before the generalized finish.

namespace sospnp::detail {

namespace {
double weight_of(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index j) {
  return v.size() == 0 ? 1.0 : v[j];
}
}  // namespace

GeneralizedCost build_generalized_point_line_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                                  const Eigen::Ref<const Eigen::VectorXd>& weights,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                                                  const Eigen::Ref<const Eigen::Matrix3Xd>& line_origins,
                                                  const Eigen::Ref<const Eigen::VectorXd>& line_weights) {
  GeneralizedCost gc;
  const Eigen::Index n = points.cols();
  const bool weighted = weights.size() == n && n > 0;
  const PointLineShift sh = point_line_shift(points, weights, lines3d, line_weights);
  if (sh.first_point >= 0)
    gc.ray_origin = origins.col(sh.first_point);
  else if (sh.first_line >= 0)
    gc.ray_origin = line_origins.col(sh.first_line);
  const RankOneMoments moments = line_moments(lines3d, normals, line_weights, sh.wmax, sh.origin);
  RayOrigins rays;
  rays.data = origins.data();
  rays.stride = origins.outerStride();
  rays.ref = gc.ray_origin.data();
  // Unweighted points enter build_cost's pass with weight 1, not 1 / wmax (line_cost.cc).
  const Eigen::VectorXd w = weighted         ? Eigen::VectorXd(weights)
                            : sh.wmax != 1.0 ? Eigen::VectorXd::Ones(n)
                                             : Eigen::VectorXd();
  gc.cost = build_cost(points, bearings, w, sh.wmax, sh.origin, &moments, &rays);
  // The lines' share of RayOrigins::sums (raw units, weights v / wmax): per line point, Q = n n^T
  // enters sum Q as -(n n^T) in the slot of sum u u^T (sum Q = (sum w) I - sum w u u^T), and
  // e = Q c = n (n^T c).
  double sums[20];
  for (int j = 0; j < 20; ++j) sums[j] = rays.sums[j];
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    const double v = weight_of(line_weights, j) / sh.wmax;
    if (!(v > 0)) continue;
    const Eigen::Vector3d nj = unit(normals.col(j));
    const Eigen::Vector3d c = line_origins.col(j) - gc.ray_origin;
    const double nn[6] = {nj[0] * nj[0], nj[0] * nj[1], nj[0] * nj[2],
                          nj[1] * nj[1], nj[1] * nj[2], nj[2] * nj[2]};
    const Eigen::Vector3d e = v * nj.dot(c) * nj;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d p = lines3d.col(2 * j + k) - sh.origin;
      for (int a = 0; a < 6; ++a) sums[a] -= v * nn[a];
      for (int a = 0; a < 3; ++a) {
        sums[7 + a] += e[a];
        for (int b = 0; b < 3; ++b) sums[10 + 3 * a + b] += e[a] * p[b];
      }
      sums[19] += c.dot(e);
    }
  }
  gc.origins_checked = rays.finite && line_origins.allFinite();
  finish_generalized_cost(sums, sh.wmax, gc);
  return gc;
}

double generalized_line_eq1_cost(const GeneralizedCost& gc, const Eigen::Matrix3d& R,
                                 const Eigen::Vector3d& t, const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& line_origins,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& axes,
                                 const Eigen::Ref<const Eigen::VectorXd>& line_weights,
                                 int* positive_depths) {
  // x = R (P - o) + (t + R o - c_ref) - (d - c_ref), as generalized_eq1_cost.
  const Eigen::Vector3d o = gc.cost.origin;
  const Eigen::Vector3d t_shift = t + R * o - gc.ray_origin;
  double e = 0;
  int count = 0;
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    const Eigen::Vector3d nj = unit(normals.col(j)), a = unit(axes.col(j));
    const Eigen::Vector3d shift = t_shift - (line_origins.col(j) - gc.ray_origin);
    const double v = weight_of(line_weights, j);
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d x = R * (lines3d.col(2 * j + k) - o) + shift;
      count += a.dot(x) > 0;
      if (v > 0) e += v * nj.dot(x) * nj.dot(x);
    }
  }
  if (positive_depths) *positive_depths = count;
  return e;
}

}  // namespace sospnp::detail
