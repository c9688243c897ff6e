// The rig's points-and-lines front door: certified PnPL for a camera rig, an instance of the one
// pipeline (detail::solve_problem, src/solve_pnp.cc) on the generalized quartic of
// geometry/generalized_line_cost.h:
//
//   E(R, t) = sum_i w_i |Q_i (R X_i + t - c_i)|^2 + sum_j v_j sum_k (n_j^T (R P_jk + t - d_j))^2
//
//   rays, lines (rig frame) -> one affine cost (t eliminated) -> the stages of every geometry,
//   with E evaluated directly for the ranking and, for the in-front bound, the depth forms of
//   the points along their bearings and of the lines' points along their camera's optical axis,
//   each from its own camera centre (docs/lines.md, "Rigs").
//
// Points only: solve_generalized_pnp's result. One centre with every line's axis z (one camera
// at the identity, or any camera centre with R_k = I): solve_pnpl's, translations shifted by the
// centre. A gravity prior (docs/gravity.md), w_g |R g_w - g_rig|^2 with g_rig in the rig frame,
// enters the quartic by the central gravity_stage and E's evaluations by gravity_cost.
// Assumes: inputs of any scale, bearings, normals and axes of any non-zero length.
#include <Eigen/Eigenvalues>
#include <cmath>
#include <string>
#include <vector>

#include "geometry/generalized_line_cost.h"
#include "geometry/gravity_prior.h"
#include "geometry/line_cost.h"
#include "sos/cell600.h"
#include "sospnp/generalized.h"
#include "sospnp/pnpl.h"
#include "stages.h"

namespace sospnp {

namespace {

using Cols = Eigen::Ref<const Eigen::Matrix3Xd>;
using Vec = Eigen::Ref<const Eigen::VectorXd>;

// Every origin that counts is c (weight > 0, or no weights) and every line is seen along z: the
// central problem with its camera centre at c.
bool central_z(const Cols& C, const Vec& w, const Cols& D, const Cols& A, const Vec& v, Eigen::Vector3d& c) {
  bool found = false;
  auto same = [&](const Eigen::Vector3d& o) {
    if (!found) c = o, found = true;
    return o == c;
  };
  for (Eigen::Index i = 0; i < C.cols(); ++i)
    if ((w.size() == 0 || w[i] > 0) && !same(C.col(i))) return false;
  for (Eigen::Index j = 0; j < D.cols(); ++j) {
    if (!(v.size() == 0 || v[j] > 0)) continue;
    if (!same(D.col(j))) return false;
    if (A.cols() != 0 && detail::unit(A.col(j)) != Eigen::Vector3d::UnitZ()) return false;
  }
  if (!found) c.setZero();
  return true;
}

// All lines parallel (the rig slides along them): D = sum v d d^T has rank one.
bool lines_parallel(const Cols& L, const Vec& v) {
  Eigen::Matrix3d dd = Eigen::Matrix3d::Zero();
  for (Eigen::Index j = 0; j < L.cols() / 2; ++j)
    if (v.size() == 0 || v[j] > 0) {
      const Eigen::Vector3d d = detail::unit(L.col(2 * j + 1) - L.col(2 * j));
      dd += (v.size() ? v[j] : 1.0) * d * d.transpose();
    }
  const Eigen::Vector3d ev =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(dd, Eigen::EigenvaluesOnly).eigenvalues();
  return !(ev[1] > 1e-12 * ev[2]);
}

detail::CostStage rig_line_cost_stage(const detail::GeneralizedCost& gc, const Cols& X, const Cols& L,
                                      const Vec& w, const Vec& v, const GravityPrior& gravity) {
  using namespace detail;
  CostStage out{gc.cost};
  const Cost& cost = out.cost;
  out.units = cost.to_input_units();
  out.cost_scale = (cost.quartic.G.cwiseProduct(Basis4::get().centre)).sum() * out.units;
  // As the central PnPL (fewer than three blocks, sum Q singular, points on one line), with the
  // lines alone leaving the pose free when all are parallel (through one point is no longer
  // degenerate when the centres differ); a prior fixes two degrees of freedom, as a block does.
  const int points = detail::count_positive(w, X.cols()), lines = detail::count_positive(v, L.cols() / 2);
  out.degenerate = points + lines < (gravity.weight > 0 ? 2 : 3) || !cost.translation_determined ||
                   cost.collinear || !(cost.P.trace() + gc.k > 0.5) || !std::isfinite(out.units) ||
                   (points == 0 && lines_parallel(L, v));
  out.has_start = true;
  out.start = generalized_rotation_estimate(gc);
  detail::gravity_stage(out, gravity);
  return out;
}

// The rig's points and lines: E with origins evaluated directly; the in-front bound on the
// depth forms of the points (along u_i from c_i) and of the lines' points (along their camera's
// axis from its centre d_j).
struct RigLineProblem final : detail::Problem {
  const detail::GeneralizedCost& gc;
  const Cols &points3d, &bearings, &origins, &lines3d, &normals, &line_origins;
  const Eigen::Matrix3Xd& axes;
  const Vec &weights, &line_weights;
  RigLineProblem(const detail::CostStage& cs, const detail::GeneralizedCost& g, const Cols& X, const Cols& U,
                 const Cols& C, const Cols& L, const Cols& N, const Cols& D, const Eigen::Matrix3Xd& A,
                 const Vec& w, const Vec& v)
      : Problem(cs, static_cast<int>(X.cols() + L.cols())),
        gc(g),
        points3d(X),
        bearings(U),
        origins(C),
        lines3d(L),
        normals(N),
        line_origins(D),
        axes(A),
        weights(w),
        line_weights(v) {}
  void evaluate(Solution& s) const override {
    s.t = gc.translation(s.R);
    int front_points = 0, front_lines = 0;
    s.cost = detail::generalized_eq1_cost(gc, s.R, s.t, points3d, bearings, origins, weights, &front_points) +
             detail::generalized_line_eq1_cost(gc, s.R, s.t, lines3d, normals, line_origins, axes,
                                               line_weights, &front_lines) +
             detail::gravity_cost(cs.cost, s.R);
    s.n_positive_depth = front_points + front_lines;
  }
  // No minimal solver of rigs with lines: on three blocks, Newton from the 600-cell's 60 starts
  // (the exact poses of a minimal sample tie at E = 0; the slices find the others); on two with a
  // prior, prior_minimal_stage (the same starts).
  void minimal_minima(detail::Minima& minima) const override {
    const int blocks = detail::count_positive(weights, points3d.cols()) +
                       detail::count_positive(line_weights, normals.cols());
    if (detail::prior_minimal_stage(cs, blocks, minima) || blocks != 3) return;
    for (const Eigen::Vector4d& q0 : detail::cell600_starts()) minima.add_polished(cs.cost.quartic, q0);
  }
  detail::InFrontStage in_front(const detail::Ranking& ranking, const SolveOptions& options) const override;
};

detail::InFrontStage RigLineProblem::in_front(const detail::Ranking& ranking,
                                              const SolveOptions& options) const {
  using namespace detail;
  const Eigen::Index n = points3d.cols(), k = lines3d.cols();
  Eigen::Matrix3Xd X(3, n + k), B(3, n + k), O(3, n + k);
  X << points3d, lines3d;
  O.leftCols(n) = origins;
  for (Eigen::Index i = 0; i < n; ++i) B.col(i) = unit(bearings.col(i));
  for (Eigen::Index i = 0; i < k; ++i) {
    B.col(n + i) = unit(axes.col(i / 2));
    O.col(n + i) = line_origins.col(i / 2);
  }
  std::vector<Eigen::Matrix4d> depths;
  std::vector<Eigen::Vector3d> shifts;
  depths.reserve(n + k);
  shifts.reserve(n + k);
  for (Eigen::Index i = 0; i < n + k; ++i) {
    depths.push_back(generalized_depth_form(gc, X.col(i), B.col(i), O.col(i)));
    shifts.push_back(B.col(i));
  }
  // E's translation block (origins do not enter it): sum_i w_i (I - u_i u_i^T) + sum_j v_j 2 n_j n_j^T.
  Eigen::Matrix3d Q = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double w = weights.size() ? weights[i] : 1.0;
    if (w > 0) Q += w * (Eigen::Matrix3d::Identity() - B.col(i) * B.col(i).transpose());
  }
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    const double v = line_weights.size() ? line_weights[j] : 1.0;
    const Eigen::Vector3d nj = unit(normals.col(j));
    if (v > 0) Q += 2 * v * nj * nj.transpose();
  }
  InFrontStage out = in_front_bound(cs, depths, shifts, Q, ranking, options);
  if (out.found) {
    evaluate(out.pose);
    mark_depth_near_zero(X, B, O, out);
  }
  return out;
}

void shift_translations(PnPResult& r, const Eigen::Vector3d& c) {
  r.t += c;
  for (Solution& s : r.solutions) s.t += c;
}

}  // namespace

PnPResult solve_generalized_pnpl(const Cols& points3d, const Cols& bearings, const Cols& origins,
                                 const Cols& lines3d, const Cols& line_normals, const Cols& line_origins,
                                 const Cols& line_axes, const Vec& weights, const Vec& line_weights,
                                 const SolveOptions& options) {
  return solve_generalized_pnpl(points3d, bearings, origins, lines3d, line_normals, line_origins, line_axes,
                                weights, line_weights, GravityPrior(), options);
}

PnPResult solve_generalized_pnpl(const Cols& points3d, const Cols& bearings, const Cols& origins,
                                 const Cols& lines3d, const Cols& line_normals, const Cols& line_origins,
                                 const Cols& line_axes, const Vec& weights, const Vec& line_weights,
                                 const GravityPrior& gravity, const SolveOptions& options) {
  using namespace detail;
  detail::check_pnpl_input(points3d, bearings, &origins, lines3d, line_normals, &line_origins, &line_axes,
                           weights, line_weights);
  check_gravity(gravity);
  const int min_points = gravity.weight > 0 ? 2 : 3;
  if (line_normals.cols() == 0 && points3d.cols() >= min_points &&
      detail::count_positive(weights, points3d.cols()) >= min_points)  // no lines: the rig's
    return solve_generalized_pnp(points3d, bearings, origins, weights, gravity, options);
  Eigen::Vector3d c;
  if (central_z(origins, weights, line_origins, line_axes, line_weights, c)) {  // one camera at c, R_k = I
    PnPResult r =
        solve_pnpl(points3d, bearings, lines3d, line_normals, weights, line_weights, gravity, options);
    if (r.status != Status::kDegenerate) shift_translations(r, c);
    return r;
  }
  Eigen::Matrix3Xd axes = line_axes;
  if (axes.cols() == 0) axes = Eigen::Vector3d::UnitZ().replicate(1, line_normals.cols());
  const GeneralizedCost gc = build_generalized_point_line_cost(points3d, bearings, origins, weights, lines3d,
                                                               line_normals, line_origins, line_weights);
  const CostStage cs = rig_line_cost_stage(gc, points3d, lines3d, weights, line_weights, gravity);
  if (cs.degenerate) return degenerate_result(cs, static_cast<int>(points3d.cols() + lines3d.cols()));
  return solve_problem(RigLineProblem(cs, gc, points3d, bearings, origins, lines3d, line_normals,
                                      line_origins, axes, weights, line_weights),
                       options);
}

}  // namespace sospnp
