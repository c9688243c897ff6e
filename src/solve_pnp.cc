// The front door: certified PnP as a pipeline of named stages (stages.h), one for every
// geometry (solve_problem; the central camera's instance here, the rig's in
// solve_generalized_pnp.cc):
//
//   inputs -> cost -> lower bound -> candidate minima -> choice of the pose -> in front / wedges
//          -> status -> result.
#include "sospnp/solve_pnp.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "geometry/gravity_prior.h"
#include "sos/cell600.h"
#include "sospnp/camera.h"
#include "stages.h"
#include "status.h"

namespace sospnp {

namespace detail {

PnPResult solve_problem(const Problem& problem, const SolveOptions& options) {
  const CostStage& cs = problem.cs;
  const int n_points = problem.n_points;
  if (cs.degenerate) return degenerate_result(cs, n_points);
  const Tolerance tolerance{options.certify_abs_tolerance * cs.cost_scale, options.certify_rel_tolerance};
  const bool searches = options.method == Method::kAuto || options.method == Method::kSlices;

  Minima minima;
  const BoundStage bound = bound_stage(cs, options, tolerance, minima);
  SliceStage slices;
  if (options.method == Method::kSlices || (options.method == Method::kAuto && !bound.certifies))
    slices_stage(cs, options, minima, slices);
  problem.minimal_minima(minima);
  Ranking ranking = rank_stage(problem, minima);
  // auto, slices: when the lowest minimum puts most points behind the camera (Eq. (1) ignores
  // the sign of depth) and no minimum in front ties with it (a planar scene's twin does), the
  // pose wanted is the lowest minimum in front, which the candidates so far need not include
  // (the slice minima crowd into the lowest basin): search the other minima with the slices and
  // Newton polish from the 60 starts of the 600-cell.
  if (searches && choice_stage(ranking, n_points, tolerance).global_min_behind) {
    if (!slices.ran) slices_stage(cs, options, minima, slices);
    for (const Eigen::Vector4d& q0 : cell600_starts()) minima.add_polished(cs.cost.quartic, q0);
    ranking = rank_stage(problem, minima);
  }
  Choice choice = choice_stage(ranking, n_points, tolerance);
  // auto: the proofs beyond Algorithm 1. Global minimum behind the camera: the bound over the
  // poses in front (depth constraints). Otherwise, where Algorithm 1's bound does not close on
  // the pose: the wedge branch and bound.
  WedgeStage wedges;
  InFrontStage in_front;
  if (options.method == Method::kAuto && bound.sdp_status != SdpStatus::kNumericalError) {
    if (choice.global_min_behind) {
      in_front = problem.in_front(ranking, options);
      // The pose in front found, proven or not, is the one returned (Status::kBehindCamera
      // promises the best one found with every point in front; docs/in_front.md).
      if (in_front.found) {
        ranking.solutions.push_back(in_front.pose);
        std::sort(ranking.solutions.begin(), ranking.solutions.end(),
                  [](const Solution& a, const Solution& b) { return a.cost < b.cost; });
        choice = choice_stage(ranking, n_points, tolerance);
        for (const Solution& s : ranking.solutions)
          if (s.cost == in_front.pose.cost && s.q == in_front.pose.q) choice.pose = &s;
      }
    } else if (!(choice.pose->cost - bound.lower_bound <= tolerance(choice.pose->cost))) {
      wedges = wedge_stage(cs, options, minima);
      ranking = rank_stage(problem, minima);
      choice = choice_stage(ranking, n_points, tolerance);
    }
  }
  const Verdict verdict =
      decide_status(options.method, bound, slices, ranking, choice, tolerance, Proofs{&wedges, &in_front});

  PnPResult res;
  res.n_points = n_points;
  res.cost_scale = cs.cost_scale;
  res.iterations = bound.iterations;
  res.gamma = bound.gamma;
  res.slice_iterations = slices.iterations;
  res.n_slices = slices.n_slices;
  res.slice_bound = slices.bound;
  const Solution& best = *choice.pose;
  res.R = best.R;
  res.t = best.t;
  res.q = best.q;
  res.cost = best.cost;
  res.n_positive_depth = best.n_positive_depth;
  // An upper bound on the global minimum: the lowest cost found (whatever pose is returned).
  res.upper_bound = slices.ran ? std::min(slices.bound, choice.best_cost) : choice.best_cost;
  res.lower_bound = verdict.lower_bound;
  res.gap = res.cost - res.lower_bound;
  res.rel_gap = res.gap / std::max({res.cost, 1e-12 * res.cost_scale, std::numeric_limits<double>::min()});
  res.status = verdict.status;
  res.certified = verdict.certified;
  res.certificate = verdict.certificate;
  res.n_sdps = (options.method == Method::kSlices ? 0 : 1) + wedges.n_sdps + in_front.n_sdps;
  distinct_minima(ranking.solutions, choice.pose, cs.cost_scale);
  res.solutions = std::move(ranking.solutions);
  return res;
}

}  // namespace detail

namespace {

// The central camera: a point with its bearing, Eq. (1) of the paper.
struct CentralProblem final : detail::Problem {
  const Eigen::Ref<const Eigen::Matrix3Xd>& points3d;
  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings;
  const Eigen::Ref<const Eigen::VectorXd>& weights;
  CentralProblem(const detail::CostStage& cs, const Eigen::Ref<const Eigen::Matrix3Xd>& X,
                 const Eigen::Ref<const Eigen::Matrix3Xd>& U, const Eigen::Ref<const Eigen::VectorXd>& w)
      : Problem(cs, static_cast<int>(X.cols())), points3d(X), bearings(U), weights(w) {}
  void evaluate(Solution& s) const override {
    s.t = cs.cost.translation(s.R);
    s.cost = detail::eq1_cost(cs.cost, s.R, s.t, points3d, bearings, weights, &s.n_positive_depth);
  }
  // Three points: P3P; two with a prior: prior_minimal_stage.
  void minimal_minima(detail::Minima& minima) const override {
    if (detail::prior_minimal_stage(cs, detail::count_positive(weights, points3d.cols()), minima)) return;
    detail::p3p_stage(cs, points3d, bearings, minima);
  }
  detail::InFrontStage in_front(const detail::Ranking& ranking, const SolveOptions& options) const override {
    return detail::in_front_stage(cs, points3d, bearings, weights, ranking, options);
  }
};

}  // namespace

// K is just a pinhole camera: one path from pixels to bearings (Camera::to_bearings), one check
// of K (check_camera_matrix, in Camera::from_K).
Eigen::Matrix3Xd pixels_to_bearings(const Eigen::Ref<const Eigen::Matrix2Xd>& pixels,
                                    const Eigen::Matrix3d& K) {
  return Camera::from_K(K).to_bearings(pixels);
}

PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                    const Eigen::Ref<const Eigen::VectorXd>& weights, const SolveOptions& options) {
  return solve_pnp(points3d, bearings, weights, GravityPrior(), options);
}

PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                    const Eigen::Ref<const Eigen::VectorXd>& weights, const GravityPrior& gravity,
                    const SolveOptions& options) {
  using namespace detail;
  check_gravity(gravity);
  const bool prior = gravity.weight > 0;  // two points and the vertical fix the pose
  check_counts(points3d, bearings, weights, nullptr, prior ? 2 : 3);
  // The values of points and bearings are checked in build_cost's pass (Cost::values_checked);
  // where it saw a bad one, check_values names it.
  CostStage cs = cost_stage(points3d, bearings, weights);
  if (!cs.cost.values_checked) check_values(points3d, bearings, nullptr);
  if (prior) {
    cs.degenerate =
        degenerate_cost(cs, cs.cost.collinear && gravity_fixes_line(points3d, weights, gravity.world));
    gravity_stage(cs, gravity);
  }
  return solve_problem(CentralProblem(cs, points3d, bearings, weights), options);
}

PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings, const SolveOptions& options) {
  return solve_pnp(points3d, bearings, Eigen::VectorXd(), options);
}

PnPResult solve_pnp_pixels(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                           const Eigen::Ref<const Eigen::Matrix2Xd>& pixels, const Eigen::Matrix3d& K,
                           const SolveOptions& options) {
  if (pixels.cols() != points3d.cols())
    throw InvalidInput("points2d: expected " + std::to_string(points3d.cols()) +
                       " points (one per 3D point), got " + std::to_string(pixels.cols()));
  return solve_pnp(points3d, pixels_to_bearings(pixels, K), options);
}

}  // namespace sospnp
