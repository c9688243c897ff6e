// The generalized front door: certified PnP from rays (origins, bearings) of a camera rig, the
// rig's instance of the one pipeline (detail::solve_problem, src/solve_pnp.cc) on the
// generalized quartic (geometry/generalized_cost.h):
//
//   rays -> generalized cost -> the stages of every geometry, with Eq. (1) with origins for the
//        ranking, gP3P for three rays and the rays' depth forms for the in-front bound.
//
// When all origins coincide every stage sees solve_pnp's data bit for bit; only the translation
// is shifted by the common origin. A gravity prior (docs/gravity.md) w_g |R g_w - g_rig|^2, g_rig
// measured in the rig frame (the pose is rig-from-world), enters the quartic by the central
// gravity_stage and every evaluation by gravity_cost.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "geometry/gravity_prior.h"
#include "sos/depth_bound.h"
#include "sospnp/generalized.h"
#include "sospnp/gp3p.h"
#include "sospnp/rig.h"
#include "stages.h"

namespace sospnp {

namespace {

// fixed_about_line: a prior fixes the rotation about the points' line (gravity_fixes_line).
detail::CostStage generalized_cost_stage(const detail::GeneralizedCost& gc, bool fixed_about_line) {
  using namespace detail;
  CostStage out{gc.cost};
  const Cost& cost = out.cost;
  out.units = cost.to_input_units();
  out.cost_scale = (cost.quartic.G.cwiseProduct(Basis4::get().centre)).sum() * out.units;
  // All bearings parallel, all points coincide or lie on one line (e.g. all on one ray): no
  // unique pose exists. (trace(P) + k = 1 after normalisation unless the points coincide.)
  out.degenerate = !cost.translation_determined || (cost.collinear && !fixed_about_line) ||
                   !(cost.P.trace() + gc.k > 0.5) || !std::isfinite(out.units);
  if (!gc.central) {
    out.has_start = true;
    out.start = generalized_rotation_estimate(gc);
  }
  return out;
}

// Three rays: the gP3P poses are all the exact minima in front of the cameras.
void gp3p_stage(const detail::CostStage& cs, const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::Matrix3Xd>& origins, detail::Minima& minima) {
  if (points3d.cols() != 3) return;
  const Eigen::Matrix3d X3 = points3d, U3 = bearings, C3 = origins;
  for (const Pose& p : gp3p(X3, U3, C3))
    minima.add_polished(cs.cost.quartic, detail::rotation_to_quaternion(p.R));
}

// in_front_stage (stages.h) with the depths of the rays (origins included): the certified
// minimum over the poses with every point in front of its camera (docs/in_front.md).
detail::InFrontStage generalized_in_front(const detail::CostStage& cs, const detail::GeneralizedCost& gc,
                                          const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                          const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                          const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                          const Eigen::Ref<const Eigen::VectorXd>& weights,
                                          const detail::Ranking& ranking, const SolveOptions& options) {
  using namespace detail;
  if (gc.central) {  // the central stage, bit for bit; translations shifted by the origin
    InFrontStage out = in_front_stage(cs, points3d, bearings, weights, ranking, options);
    out.pose.t += gc.ray_origin;
    return out;
  }
  const int n = static_cast<int>(points3d.cols());
  std::vector<Eigen::Matrix4d> depths;
  depths.reserve(n);
  for (int i = 0; i < n; ++i)
    depths.push_back(generalized_depth_form(gc, points3d.col(i), bearings.col(i), origins.col(i)));
  InFrontStage out = in_front_bound(cs, depths, bearings, weights, ranking, options);
  if (out.found) {
    Solution& s = out.pose;
    s.t = gc.translation(s.R);
    s.cost = generalized_eq1_cost(gc, s.R, s.t, points3d, bearings, origins, weights, &s.n_positive_depth) +
             gravity_cost(cs.cost, s.R);
    mark_depth_near_zero(points3d, bearings, origins, out);
  }
  return out;
}

// The rig: a point with its ray (origin and bearing), Eq. (1) with origins. Central rays (one
// origin) are the central problem bit for bit, translations shifted by the origin.
struct RigProblem final : detail::Problem {
  const detail::GeneralizedCost& gc;
  const Eigen::Ref<const Eigen::Matrix3Xd>& points3d;
  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings;
  const Eigen::Ref<const Eigen::Matrix3Xd>& origins;
  const Eigen::Ref<const Eigen::VectorXd>& weights;
  RigProblem(const detail::CostStage& cs, const detail::GeneralizedCost& g,
             const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Ref<const Eigen::Matrix3Xd>& U,
             const Eigen::Ref<const Eigen::Matrix3Xd>& C, const Eigen::Ref<const Eigen::VectorXd>& w)
      : Problem(cs, static_cast<int>(X.cols())), gc(g), points3d(X), bearings(U), origins(C), weights(w) {}
  void evaluate(Solution& s) const override {
    if (gc.central) {
      s.t = cs.cost.translation(s.R);
      s.cost = detail::eq1_cost(cs.cost, s.R, s.t, points3d, bearings, weights, &s.n_positive_depth);
      s.t += gc.ray_origin;
      return;
    }
    s.t = gc.translation(s.R);
    s.cost = detail::generalized_eq1_cost(gc, s.R, s.t, points3d, bearings, origins, weights,
                                          &s.n_positive_depth) +
             detail::gravity_cost(cs.cost, s.R);  // eq1_cost adds it itself (central rays)
  }
  // Three rays: P3P / gP3P; two with a prior: prior_minimal_stage.
  void minimal_minima(detail::Minima& minima) const override {
    if (detail::prior_minimal_stage(cs, detail::count_positive(weights, points3d.cols()), minima)) return;
    if (gc.central)
      detail::p3p_stage(cs, points3d, bearings, minima);
    else
      gp3p_stage(cs, points3d, bearings, origins, minima);
  }
  detail::InFrontStage in_front(const detail::Ranking& ranking, const SolveOptions& options) const override {
    return generalized_in_front(cs, gc, points3d, bearings, origins, weights, ranking, options);
  }
};

}  // namespace

PnPResult solve_generalized_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                const Eigen::Ref<const Eigen::VectorXd>& weights,
                                const SolveOptions& options) {
  return solve_generalized_pnp(points3d, bearings, origins, weights, GravityPrior(), options);
}

PnPResult solve_generalized_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                const Eigen::Ref<const Eigen::VectorXd>& weights, const GravityPrior& gravity,
                                const SolveOptions& options) {
  using namespace detail;
  check_gravity(gravity);
  const bool prior = gravity.weight > 0;  // two rays and the vertical fix the pose
  check_counts(points3d, bearings, weights, &origins, prior ? 2 : 3);
  // The values of points, bearings and origins are checked in build_generalized_cost's pass
  // (Cost::values_checked, GeneralizedCost::origins_checked); where it saw a bad one,
  // check_values names it.
  const GeneralizedCost gc = build_generalized_cost(points3d, bearings, origins, weights);
  if (!gc.cost.values_checked || !gc.origins_checked) check_values(points3d, bearings, &origins);
  CostStage cs = generalized_cost_stage(
      gc, prior && gc.cost.collinear && gravity_fixes_line(points3d, weights, gravity.world));
  gravity_stage(cs, gravity);
  return solve_problem(RigProblem(cs, gc, points3d, bearings, origins, weights), options);
}

PnPResult solve_rig_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                        const SolveOptions& options) {
  return solve_rig_pnp(points3d, observations, camera_index, rig, GravityPrior(), options);
}

PnPResult solve_rig_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                        const GravityPrior& gravity, const SolveOptions& options) {
  rig.validate();
  if (observations.cols() != points3d.cols())
    throw InvalidInput("points2d: expected " + std::to_string(points3d.cols()) +
                       " observations (one per 3D point), got " + std::to_string(observations.cols()));
  Eigen::Matrix3Xd C, U;
  rig.rays(observations, camera_index, C, U);
  if (!U.allFinite()) throw InvalidInput("points2d: a pixel could not be undistorted (no inverse)");
  return solve_generalized_pnp(points3d, U, C, Eigen::VectorXd(), gravity, options);
}

void solve_generalized_pnp_batch(const GeneralizedBatchInput& in, const SolveOptions& batch_options,
                                 int num_threads, const BatchOutputView& out) {
  SolveOptions options = batch_options;
  options.num_threads = 1;  // parallel over problems
  detail::run_batch(
      in.offsets, in.m, num_threads,
      [&](int64_t, int64_t begin, int64_t n, Eigen::Matrix3Xd&) {
        const Eigen::Map<const Eigen::Matrix3Xd> X(in.points3d + 3 * begin, 3, n);
        const Eigen::Map<const Eigen::Matrix3Xd> U(in.bearings + 3 * begin, 3, n);
        const Eigen::Map<const Eigen::Matrix3Xd> C(in.origins + 3 * begin, 3, n);
        return solve_generalized_pnp(X, U, C, Eigen::VectorXd(), options);
      },
      out);
}

}  // namespace sospnp
