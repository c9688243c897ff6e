// The points-and-lines front door: certified PnPL, the third instance of the one pipeline
// (detail::solve_problem, src/solve_pnp.cc) on the quartic of geometry/line_cost.h:
//
//   E(R, t) = sum_i w_i |(I - u_i u_i^T)(R X_i + t)|^2 + sum_j v_j sum_k (n_j^T (R P_jk + t))^2
//
//   points, lines -> one cost (both kinds of projector, t eliminated) -> the stages of every
//   geometry, with E evaluated directly for the ranking and the depth forms of the points and
//   of the lines' points (z) for the in-front bound (docs/lines.md).
//
// Assumes: unit-free inputs of any scale (normalised in the cost), bearings and normals of any
// non-zero length. On a minimal sample (three blocks) the candidates include every pose of the
// minimal solver (P3L, P2P1L, P1P2L: sospnp/minimal_pnpl.h).
#include <cmath>
#include <string>
#include <vector>

#include "geometry/gravity_prior.h"
#include "geometry/line_cost.h"
#include "sos/cell600.h"
#include "sospnp/minimal_pnpl.h"
#include "sospnp/p3p.h"
#include "sospnp/pnpl.h"
#include "sospnp/solve_pnp.h"
#include "stages.h"

namespace sospnp {

namespace {

using Cols = Eigen::Ref<const Eigen::Matrix3Xd>;
using Vec = Eigen::Ref<const Eigen::VectorXd>;

detail::CostStage point_line_cost_stage(const Cols& X, const Cols& U, const Cols& L, const Cols& N,
                                        const Vec& w, const Vec& v, const GravityPrior& gravity) {
  using namespace detail;
  CostStage out{build_point_line_cost(X, U, w, L, N, v)};
  const Cost& cost = out.cost;
  out.units = cost.to_input_units();
  out.cost_scale = (cost.quartic.G.cwiseProduct(Basis4::get().centre)).sum() * out.units;
  // Fewer than three blocks (each fixes two of the six degrees of freedom; a gravity prior two
  // more), sum Q singular, all points on one line, or lines alone that leave the pose free: no
  // unique pose (docs/lines.md).
  const int points = detail::count_positive(w, X.cols()), lines = detail::count_positive(v, N.cols());
  out.degenerate = points + lines < (gravity.weight > 0 ? 2 : 3) || !cost.translation_determined ||
                   cost.collinear || !(cost.P.trace() > 0.5) || !std::isfinite(out.units) ||
                   (points == 0 && lines_leave_pose_free(L, v, true, cost.scale * cost.scale));
  detail::gravity_stage(out, gravity);
  return out;
}

// The points and the lines' points, each with the direction its depth is measured along: the
// bearing of a point, the optical axis (z) for a line's point.
struct DepthPoints {
  Eigen::Matrix3Xd X, B;
};
DepthPoints depth_points(const Cols& points3d, const Cols& bearings, const Cols& lines3d) {
  DepthPoints d;
  const Eigen::Index n = points3d.cols(), k = lines3d.cols();
  d.X.resize(3, n + k);
  d.B.resize(3, n + k);
  d.X << points3d, lines3d;
  d.B.leftCols(n) = bearings;
  d.B.rightCols(k).colwise() = Eigen::Vector3d::UnitZ();
  return d;
}

// The point-and-line problem (geometry/line_cost.h): ranking by E evaluated directly; the
// in-front bound on the depth forms of the points (along u_i) and of the lines' points (z).
struct PointLineProblem final : detail::Problem {
  const Cols &points3d, &bearings, &lines3d, &normals;
  const Vec &weights, &line_weights;
  PointLineProblem(const detail::CostStage& cs, const Cols& X, const Cols& U, const Cols& L, const Cols& N,
                   const Vec& w, const Vec& v)
      : Problem(cs, static_cast<int>(X.cols() + L.cols())),
        points3d(X),
        bearings(U),
        lines3d(L),
        normals(N),
        weights(w),
        line_weights(v) {}
  void evaluate(Solution& s) const override {
    s.t = cs.cost.translation(s.R);
    int front_points = 0, front_lines = 0;
    s.cost = detail::eq1_cost(cs.cost, s.R, s.t, points3d, bearings, weights, &front_points) +
             detail::line_eq1_cost(cs.cost, s.R, s.t, lines3d, normals, line_weights, &front_lines);
    s.n_positive_depth = front_points + front_lines;
  }
  // On a minimal sample, whose several exact poses all tie at E = 0: every pose of the minimal
  // solver, polished on the quartic (Newton from the 600-cell's 60 starts if it finds none).
  void minimal_minima(detail::Minima& minima) const override;
  detail::InFrontStage in_front(const detail::Ranking& ranking, const SolveOptions& options) const override;
};

void PointLineProblem::minimal_minima(detail::Minima& minima) const {
  const int blocks =
      detail::count_positive(weights, points3d.cols()) + detail::count_positive(line_weights, normals.cols());
  // Two blocks with a prior: prior_minimal_stage; not a minimal sample (most calls): nothing.
  if (detail::prior_minimal_stage(cs, blocks, minima) || blocks != 3) return;
  std::vector<Eigen::Index> pts, lns;  // the items of positive weight
  for (Eigen::Index i = 0; i < points3d.cols(); ++i)
    if (weights.size() == 0 || weights[i] > 0) pts.push_back(i);
  for (Eigen::Index j = 0; j < normals.cols(); ++j)
    if (line_weights.size() == 0 || line_weights[j] > 0) lns.push_back(j);
  if (pts.size() + lns.size() != 3) return;
  Eigen::Matrix<double, 3, 6> X, L;
  Eigen::Matrix3d U, N;
  for (size_t k = 0; k < pts.size(); ++k) X.col(k) = points3d.col(pts[k]), U.col(k) = bearings.col(pts[k]);
  for (size_t k = 0; k < lns.size(); ++k) {
    L.middleCols<2>(2 * k) = lines3d.middleCols<2>(2 * lns[k]);
    N.col(k) = normals.col(lns[k]);
  }
  std::vector<Pose> poses;
  if (pts.size() == 0) poses = p3l(L, N);
  if (pts.size() == 1) poses = p1p2l(X.col(0), U.col(0), L.leftCols<4>(), N.leftCols<2>());
  if (pts.size() == 2) poses = p2p1l(X.leftCols<2>(), U.leftCols<2>(), L.leftCols<2>(), N.col(0));
  if (pts.size() == 3) poses = p3p(X.leftCols<3>(), U);  // lines of weight 0
  for (const Pose& p : poses) minima.add_polished(cs.cost.quartic, detail::rotation_to_quaternion(p.R));
  if (poses.empty())
    for (const Eigen::Vector4d& q0 : detail::cell600_starts()) minima.add_polished(cs.cost.quartic, q0);
}

detail::InFrontStage PointLineProblem::in_front(const detail::Ranking& ranking,
                                                const SolveOptions& options) const {
  using namespace detail;
  const DepthPoints d = depth_points(points3d, bearings, lines3d);
  std::vector<Eigen::Matrix4d> depths;
  std::vector<Eigen::Vector3d> shifts;
  depths.reserve(d.X.cols());
  shifts.reserve(d.X.cols());
  for (Eigen::Index i = 0; i < d.X.cols(); ++i) {
    depths.push_back(depth_form(cs.cost, d.X.col(i), d.B.col(i)));
    shifts.push_back(d.B.col(i).normalized());
  }
  // E's translation block: sum_i w_i (I - u_i u_i^T) + sum_j v_j 2 n_j n_j^T.
  Eigen::Matrix3d Q = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < points3d.cols(); ++i) {
    const double w = weights.size() ? weights[i] : 1.0;
    if (w > 0) Q += w * (Eigen::Matrix3d::Identity() - shifts[i] * shifts[i].transpose());
  }
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    const double v = line_weights.size() ? line_weights[j] : 1.0;
    const Eigen::Vector3d n = normals.col(j).normalized();
    if (v > 0) Q += 2 * v * n * n.transpose();
  }
  InFrontStage out = in_front_bound(cs, depths, shifts, Q, ranking, options);
  if (out.found) {
    evaluate(out.pose);
    mark_depth_near_zero(d.X, d.B, Eigen::Matrix3Xd(3, 0), out);
  }
  return out;
}

}  // namespace

PnPResult solve_pnpl(const Cols& points3d, const Cols& bearings, const Cols& lines3d,
                     const Cols& line_normals, const Vec& weights, const Vec& line_weights,
                     const SolveOptions& options) {
  return solve_pnpl(points3d, bearings, lines3d, line_normals, weights, line_weights, GravityPrior(),
                    options);
}

PnPResult solve_pnpl(const Cols& points3d, const Cols& bearings, const Cols& lines3d,
                     const Cols& line_normals, const Vec& weights, const Vec& line_weights,
                     const GravityPrior& gravity, const SolveOptions& options) {
  using namespace detail;
  detail::check_pnpl_input(points3d, bearings, nullptr, lines3d, line_normals, nullptr, nullptr, weights,
                           line_weights);
  check_gravity(gravity);
  const int n_depths = static_cast<int>(points3d.cols() + lines3d.cols());
  const int min_points = gravity.weight > 0 ? 2 : 3;
  if (line_normals.cols() == 0 && points3d.cols() >= min_points &&
      detail::count_positive(weights, points3d.cols()) >=
          min_points)  // no lines: the central camera, bit for bit
    return solve_pnp(points3d, bearings, weights, gravity, options);
  const CostStage cs =
      point_line_cost_stage(points3d, bearings, lines3d, line_normals, weights, line_weights, gravity);
  if (cs.degenerate) return degenerate_result(cs, n_depths);
  return solve_problem(PointLineProblem(cs, points3d, bearings, lines3d, line_normals, weights, line_weights),
                       options);
}

Eigen::Matrix3Xd line_normals(const Eigen::Ref<const Eigen::Matrix3Xd>& end_bearings, const char* name) {
  if (end_bearings.cols() % 2 != 0)
    throw InvalidInput(std::string(name) + ": expected two bearings per segment, got " +
                       std::to_string(end_bearings.cols()));
  if (!end_bearings.allFinite()) throw InvalidInput(std::string(name) + ": contains NaN or infinite values");
  const Eigen::Index m = end_bearings.cols() / 2;
  Eigen::Matrix3Xd N(3, m);
  for (Eigen::Index j = 0; j < m; ++j) {
    const Eigen::Vector3d a = end_bearings.col(2 * j).normalized(),
                          b = end_bearings.col(2 * j + 1).normalized();
    const Eigen::Vector3d c = a.cross(b);
    // sin of the angle between the two bearings: 0 (to rounding) when the end pixels coincide
    if (!(c.norm() > 1e-12))
      throw InvalidInput(std::string(name) + ": segment " + std::to_string(j) +
                         " has two ends along the same bearing (a line needs two distinct end pixels)");
    N.col(j) = c.normalized();
  }
  return N;
}

}  // namespace sospnp
