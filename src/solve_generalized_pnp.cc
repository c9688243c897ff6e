// The generalized front door: certified PnP from rays (origins, bearings) of a camera rig, the
// stages of solve_pnp (stages.h) on the generalized quartic (geometry/generalized_cost.h):
//
//   rays -> generalized cost -> lower bound -> candidate minima (slices, gP3P, 600-cell)
//        -> ranking by Eq. (1) with origins -> choice of the pose -> status (decide_status).
//
// When all origins coincide every stage sees solve_pnp's data bit for bit; only the translation
// is shifted by the common origin.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "sos/cell600.h"
#include "sos/depth_bound.h"
#include "sospnp/generalized.h"
#include "sospnp/gp3p.h"
#include "sospnp/rig.h"
#include "stages.h"
#include "status.h"

namespace sospnp {

namespace {

// The counts and the weights. The values of points, bearings and origins are checked in
// build_generalized_cost's pass (Cost::values_checked, GeneralizedCost::origins_checked); where
// it saw a bad one, check_values names it.
void check_inputs(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                  const Eigen::Ref<const Eigen::VectorXd>& weights) {
  const auto n = points3d.cols();
  if (n < 3) throw InvalidInput("points3d: need at least 3 points (rays), got " + std::to_string(n));
  if (bearings.cols() != n)
    throw InvalidInput("bearings: expected " + std::to_string(n) + " bearings (one per point), got " +
                       std::to_string(bearings.cols()));
  if (origins.cols() != n)
    throw InvalidInput("origins: expected " + std::to_string(n) + " origins (one per point), got " +
                       std::to_string(origins.cols()));
  if (weights.size() != 0) {
    if (weights.size() != n)
      throw InvalidInput("weights: expected " + std::to_string(n) + " weights, got " +
                         std::to_string(weights.size()));
    if (!weights.allFinite() || (weights.array() < 0).any())
      throw InvalidInput("weights: must be finite and non-negative");
    if (!(weights.sum() > 0)) throw InvalidInput("weights: all weights are zero");
  }
}

void check_values(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& origins) {
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!bearings.allFinite()) throw InvalidInput("bearings: contains NaN or infinite values");
  if (!origins.allFinite()) throw InvalidInput("origins: contains NaN or infinite values");
  for (Eigen::Index i = 0; i < bearings.cols(); ++i)
    if (!(bearings.col(i).squaredNorm() > 0))
      throw InvalidInput("bearings: bearing " + std::to_string(i) + " is zero");
}

detail::CostStage generalized_cost_stage(const detail::GeneralizedCost& gc) {
  using namespace detail;
  CostStage out{gc.cost};
  const Cost& cost = out.cost;
  out.units = cost.to_input_units();
  out.cost_scale = (cost.quartic.G.cwiseProduct(Basis4::get().centre)).sum() * out.units;
  // All bearings parallel, all points coincide or lie on one line (e.g. all on one ray): no
  // unique pose exists. (trace(P) + k = 1 after normalisation unless the points coincide.)
  out.degenerate = !cost.translation_determined || cost.collinear || !(cost.P.trace() + gc.k > 0.5) ||
                   !std::isfinite(out.units);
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
  InFrontStage out = in_front_bound(cs, depths, ranking, options);
  if (out.found) {
    Solution& s = out.pose;
    s.t = gc.translation(s.R);
    s.cost = generalized_eq1_cost(gc, s.R, s.t, points3d, bearings, origins, weights, &s.n_positive_depth);
  }
  return out;
}

}  // namespace

PnPResult solve_generalized_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                const Eigen::Ref<const Eigen::VectorXd>& weights,
                                const SolveOptions& options) {
  using namespace detail;
  check_inputs(points3d, bearings, origins, weights);
  const int n_points = static_cast<int>(points3d.cols());
  const GeneralizedCost gc = build_generalized_cost(points3d, bearings, origins, weights);
  if (!gc.cost.values_checked || !gc.origins_checked) check_values(points3d, bearings, origins);
  const CostStage cs = generalized_cost_stage(gc);
  if (cs.degenerate) return degenerate_result(cs, n_points);
  const Tolerance tolerance{options.certify_abs_tolerance * cs.cost_scale, options.certify_rel_tolerance};
  const bool searches = options.method == Method::kAuto || options.method == Method::kSlices;

  Minima minima;
  const BoundStage bound = bound_stage(cs, options, tolerance, minima);
  SliceStage slices;
  if (options.method == Method::kSlices || (options.method == Method::kAuto && !bound.certifies))
    slices_stage(cs, options, minima, slices);
  if (gc.central)
    p3p_stage(cs, points3d, bearings, minima);
  else
    gp3p_stage(cs, points3d, bearings, origins, minima);
  Ranking ranking = rank_stage(cs, gc, points3d, bearings, origins, weights, minima);
  // As solve_pnp: when the lowest minimum puts most points behind their cameras (and no minimum
  // in front ties with it), search the other minima (slices, the 600-cell starts).
  if (searches && choice_stage(ranking, n_points, tolerance).global_min_behind) {
    if (!slices.ran) slices_stage(cs, options, minima, slices);
    for (const Eigen::Vector4d& q0 : cell600_starts()) minima.add_polished(cs.cost.quartic, q0);
    ranking = rank_stage(cs, gc, points3d, bearings, origins, weights, minima);
  }
  Choice choice = choice_stage(ranking, n_points, tolerance);
  // auto, as solve_pnp: the bound over the poses in front (depth constraints with origins) when
  // the global minimum is behind; else the wedges where Algorithm 1's bound does not close.
  WedgeStage wedges;
  InFrontStage in_front;
  if (options.method == Method::kAuto && bound.sdp_status != SdpStatus::kNumericalError) {
    if (choice.global_min_behind) {
      in_front = generalized_in_front(cs, gc, points3d, bearings, origins, weights, ranking, options);
      // As solve_pnp: no pose in front, the proof left to give is Eq. (1)'s global minimum.
      if (in_front.empty && !(choice.best_cost - bound.lower_bound <= tolerance(choice.best_cost))) {
        wedges = wedge_stage(cs, options, minima);
        ranking = rank_stage(cs, gc, points3d, bearings, origins, weights, minima);
        choice = choice_stage(ranking, n_points, tolerance);
      }
      // A pose in front found but not proven is still ranked: without it the pose returned
      // could be the minimum behind the camera, where Status::kBehindCamera promises the best
      // one found in front.
      if (in_front.found) {
        ranking.solutions.push_back(in_front.pose);
        std::sort(ranking.solutions.begin(), ranking.solutions.end(),
                  [](const Solution& a, const Solution& b) { return a.cost < b.cost; });
        choice = choice_stage(ranking, n_points, tolerance);
        if (in_front.closed)
          for (const Solution& s : ranking.solutions)
            if (s.cost == in_front.pose.cost && s.q == in_front.pose.q) choice.pose = &s;
      }
    } else if (!(choice.pose->cost - bound.lower_bound <= tolerance(choice.pose->cost))) {
      wedges = wedge_stage(cs, options, minima);
      ranking = rank_stage(cs, gc, points3d, bearings, origins, weights, minima);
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
  res.upper_bound = slices.ran ? std::min(slices.bound, choice.best_cost) : choice.best_cost;
  res.lower_bound = verdict.lower_bound;
  res.gap = res.cost - res.lower_bound;
  res.rel_gap = res.gap / std::max({res.cost, 1e-12 * res.cost_scale, std::numeric_limits<double>::min()});
  res.status = verdict.status;
  res.certified = verdict.certified;
  res.certificate = verdict.certificate;
  res.n_sdps = (options.method == Method::kSlices ? 0 : 1) + wedges.n_sdps + in_front.n_sdps;
  res.solutions = std::move(ranking.solutions);
  return res;
}

PnPResult solve_rig_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                        const SolveOptions& options) {
  rig.validate();
  if (observations.cols() != points3d.cols())
    throw InvalidInput("points2d: expected " + std::to_string(points3d.cols()) +
                       " observations (one per 3D point), got " + std::to_string(observations.cols()));
  Eigen::Matrix3Xd C, U;
  rig.rays(observations, camera_index, C, U);
  if (!U.allFinite()) throw InvalidInput("points2d: a pixel could not be undistorted (no inverse)");
  return solve_generalized_pnp(points3d, U, C, Eigen::VectorXd(), options);
}

namespace {

void write_failure(const BatchOutputView& out, int64_t i, Status s) {
  const double nan = std::nan("");
  std::fill(out.R + 9 * i, out.R + 9 * i + 9, nan);
  std::fill(out.t + 3 * i, out.t + 3 * i + 3, nan);
  std::fill(out.q + 4 * i, out.q + 4 * i + 4, nan);
  out.cost[i] = out.lower_bound[i] = out.gap[i] = nan;
  out.certified[i] = 0;
  out.status[i] = static_cast<int8_t>(s);
  out.iterations[i] = 0;
}

void solve_one(const GeneralizedBatchInput& in, const SolveOptions& options, int64_t i,
               const BatchOutputView& out) {
  const int64_t begin = in.offsets[i], n = in.offsets[i + 1] - in.offsets[i];
  try {
    const Eigen::Map<const Eigen::Matrix3Xd> X(in.points3d + 3 * begin, 3, n);
    const Eigen::Map<const Eigen::Matrix3Xd> U(in.bearings + 3 * begin, 3, n);
    const Eigen::Map<const Eigen::Matrix3Xd> C(in.origins + 3 * begin, 3, n);
    const PnPResult r = solve_generalized_pnp(X, U, C, Eigen::VectorXd(), options);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) out.R[9 * i + 3 * a + b] = r.R(a, b);
    for (int a = 0; a < 3; ++a) out.t[3 * i + a] = r.t[a];
    for (int a = 0; a < 4; ++a) out.q[4 * i + a] = r.q[a];
    out.cost[i] = r.cost;
    out.lower_bound[i] = r.lower_bound;
    out.gap[i] = r.gap;
    out.certified[i] = r.certified ? 1 : 0;
    out.status[i] = static_cast<int8_t>(r.status);
    out.iterations[i] = r.iterations;
  } catch (const InvalidInput&) { write_failure(out, i, Status::kInvalidInput); } catch (...) {
    write_failure(out, i, Status::kNumericalError);
  }
}

}  // namespace

void solve_generalized_pnp_batch(const GeneralizedBatchInput& in, const SolveOptions& batch_options,
                                 int num_threads, const BatchOutputView& out) {
  SolveOptions options = batch_options;
  options.num_threads = 1;  // parallel over problems
  if (in.m < 0) throw InvalidInput("offsets: need at least one entry");
  if (in.m > 0 && in.offsets[0] != 0) throw InvalidInput("offsets: must start at 0");
  for (int64_t i = 0; i < in.m; ++i)
    if (in.offsets[i + 1] < in.offsets[i]) throw InvalidInput("offsets: must be non-decreasing");
  if (num_threads <= 0) num_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int64_t chunk = 32;
  const int64_t n_chunks = (in.m + chunk - 1) / chunk;
  num_threads = static_cast<int>(std::min<int64_t>(num_threads, std::max<int64_t>(n_chunks, 1)));
  std::atomic<int64_t> next{0};
  auto worker = [&]() {
    for (int64_t c = next.fetch_add(1); c < n_chunks; c = next.fetch_add(1))
      for (int64_t i = c * chunk; i < std::min(in.m, (c + 1) * chunk); ++i) solve_one(in, options, i, out);
  };
  if (num_threads == 1) {
    worker();
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(num_threads);
  for (int k = 0; k < num_threads; ++k) pool.emplace_back(worker);
  for (auto& th : pool) th.join();
}

}  // namespace sospnp
