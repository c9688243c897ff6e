// The front door: input checks, the cost, Algorithm 1, minimiser recovery, certificate.
#include "sospnp/solve_pnp.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "cost.h"
#include "lasserre.h"
#include "refine.h"
#include "relaxation.h"
#include "slices.h"
#include "sospnp/ransac.h"

namespace sospnp {

const char* status_name(Status s) {
  switch (s) {
    case Status::kCertified: return "certified";
    case Status::kNotCertified: return "not_certified";
    case Status::kDegenerate: return "degenerate";
    case Status::kMaxIterations: return "max_iterations";
    case Status::kNumericalError: return "numerical_error";
    case Status::kInvalidInput: return "invalid_input";
    case Status::kMultipleMinima: return "multiple_minima";
    case Status::kBehindCamera: return "behind_camera";
    case Status::kBestFound: return "best_found";
    case Status::kUpperBound: return "upper_bound";
  }
  return "unknown";
}

namespace {

using detail::Cost;

void check_inputs(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::VectorXd>& weights) {
  const auto n = points3d.cols();
  if (n < 3) throw InvalidInput("points3d: need at least 3 points, got " + std::to_string(n));
  if (bearings.cols() != n)
    throw InvalidInput("bearings: expected " + std::to_string(n) + " bearings (one per point), got " +
                       std::to_string(bearings.cols()));
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!bearings.allFinite()) throw InvalidInput("bearings: contains NaN or infinite values");
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(bearings.col(i).squaredNorm() > 0))
      throw InvalidInput("bearings: bearing " + std::to_string(i) + " is zero");
  if (weights.size() != 0) {
    if (weights.size() != n)
      throw InvalidInput("weights: expected " + std::to_string(n) + " weights, got " +
                         std::to_string(weights.size()));
    if (!weights.allFinite() || (weights.array() < 0).any())
      throw InvalidInput("weights: must be finite and non-negative");
    if (!(weights.sum() > 0)) throw InvalidInput("weights: all weights are zero");
  }
}

Eigen::Matrix3d twin_rotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& n) {
  // X_cam -> -X_cam maps a planar scene's pose to R (2 n n^T - I): a rotation by pi about n.
  return R * (2.0 * n * n.transpose() - Eigen::Matrix3d::Identity());
}

// Polish the lowest distinct slice minima (up to 4, at least 0.1 rad apart) on S^3.
void add_best_slice_points(const detail::Quartic4& p4, const detail::SliceResult& sr,
                           detail::Minima& minima) {
  std::vector<int> order(sr.slice_minima.size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return sr.slice_minima[a].first < sr.slice_minima[b].first; });
  std::array<Eigen::Vector4d, 4> starts;
  int n = 0;
  for (int k : order) {
    const Eigen::Vector4d& q = sr.slice_minima[k].second;
    bool distinct = true;
    for (int j = 0; j < n; ++j) distinct = distinct && std::abs(starts[j].dot(q)) < std::cos(0.1);
    if (!distinct) continue;
    starts[n++] = q;
    if (n == static_cast<int>(starts.size())) break;
  }
  minima.add_polished(p4, sr.q_best);
  for (int j = 0; j < n; ++j) minima.add_polished(p4, starts[j]);
}

// The 120 vertices of the 600-cell, one of each antipodal pair: a uniform, deterministic set of
// 60 starts on S^3 (q and -q are the same rotation); neighbouring vertices are pi/5 apart.
const std::array<Eigen::Vector4d, 60>& cell600_starts() {
  static const std::array<Eigen::Vector4d, 60> starts = [] {
    std::vector<Eigen::Vector4d> all;
    for (int i = 0; i < 4; ++i)
      for (double s : {1.0, -1.0}) {
        Eigen::Vector4d v = Eigen::Vector4d::Zero();
        v[i] = s;
        all.push_back(v);
      }
    for (int m = 0; m < 16; ++m)
      all.emplace_back((m & 1) ? -0.5 : 0.5, (m & 2) ? -0.5 : 0.5, (m & 4) ? -0.5 : 0.5,
                       (m & 8) ? -0.5 : 0.5);
    const double phi = 0.5 * (1.0 + std::sqrt(5.0));
    const std::array<double, 4> base{0.5 * phi, 0.5, 0.5 / phi, 0.0};
    std::array<int, 4> p{0, 1, 2, 3};
    do {
      int inversions = 0;
      for (int a = 0; a < 4; ++a)
        for (int b = a + 1; b < 4; ++b) inversions += p[a] > p[b];
      if (inversions % 2) continue;  // even permutations only
      for (int m = 0; m < 8; ++m) {
        Eigen::Vector4d v;
        for (int k = 0; k < 4; ++k) v[k] = base[p[k]];
        int bit = 0;
        for (int k = 0; k < 4; ++k)
          if (v[k] != 0.0 && ((m >> bit++) & 1)) v[k] = -v[k];
        all.push_back(v);
      }
    } while (std::next_permutation(p.begin(), p.end()));
    std::array<Eigen::Vector4d, 60> out;
    int n = 0;
    for (const Eigen::Vector4d& v : all) {
      int first = 0;
      while (v[first] == 0.0) ++first;
      if (v[first] > 0 && n < 60) out[n++] = v;
    }
    return out;
  }();
  return starts;
}

}  // namespace

Eigen::Matrix3Xd pixels_to_bearings(const Eigen::Ref<const Eigen::Matrix2Xd>& pixels,
                                    const Eigen::Matrix3d& K) {
  if (!K.allFinite()) throw InvalidInput("K: contains NaN or infinite values");
  Eigen::FullPivLU<Eigen::Matrix3d> lu(K);
  if (!lu.isInvertible() || std::abs(K.determinant()) < 1e-12 * std::pow(K.norm(), 3))
    throw InvalidInput("K: camera matrix is singular");
  if (!pixels.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
  const Eigen::Matrix3d Kinv = lu.inverse();
  Eigen::Matrix3Xd b(3, pixels.cols());
  for (Eigen::Index i = 0; i < pixels.cols(); ++i) {
    b.col(i) = (Kinv * Eigen::Vector3d(pixels(0, i), pixels(1, i), 1.0)).normalized();
  }
  return b;
}

PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                    const Eigen::Ref<const Eigen::VectorXd>& weights, const SolveOptions& options) {
  check_inputs(points3d, bearings, weights);
  PnPResult res;
  res.n_points = static_cast<int>(points3d.cols());
  const Cost cost = detail::build_cost(points3d, bearings, weights);
  const double units = cost.to_input_units();
  const detail::Basis4& basis = detail::Basis4::get();
  res.cost_scale = (cost.quartic.G.cwiseProduct(basis.centre)).sum() * units;
  if (!cost.translation_determined || cost.collinear || !(cost.P.trace() > 0.5) || !std::isfinite(units)) {
    // All bearings parallel, all points coincide or lie on one line: no unique pose exists.
    res.status = Status::kDegenerate;
    res.R.setConstant(std::nan(""));
    res.t.setConstant(std::nan(""));
    res.q.setConstant(std::nan(""));
    res.cost = res.lower_bound = res.gap = res.rel_gap = std::nan("");
    return res;
  }

  const double mean_norm = res.cost_scale / units;
  const double tol_abs = options.certify_abs_tolerance * res.cost_scale;
  const auto tolerance = [&](double c) { return tol_abs + options.certify_rel_tolerance * c; };
  detail::CertifyTarget target{options.certify_abs_tolerance * mean_norm, options.certify_rel_tolerance};
  // Certify-first: a Newton polish of the linear estimate, certified in closed form (no SDP
  // iterations) when the bound closes; otherwise the interior-point method runs (certificate.h).
  Eigen::Vector4d start;
  if (options.fast_certificate) {
    start = detail::linear_rotation_estimate(cost);
    target.start = &start;
  } else {
    target.project = false;
  }
  if (cost.planar) target.twin_axis = &cost.plane_normal;

  // Algorithm 1 (relaxation, auto): a rigorous lower bound and candidate minima.
  detail::Minima minima;
  detail::SdpStatus sdp_status = detail::SdpStatus::kConverged;
  res.lower_bound = -std::numeric_limits<double>::infinity();
  res.gamma = std::nan("");
  res.slice_bound = std::nan("");
  if (options.method != Method::kSlices) {
    const detail::RelaxationOutput rel =
        options.method == Method::kLasserre
            ? detail::to_relaxation_output(detail::solve_lasserre(cost.quartic, options.sdp, &target))
            : detail::solve_relaxation(cost.quartic, options.sdp, options.formulation, &target);
    res.iterations = rel.iterations;
    res.gamma = rel.gamma * units;
    res.lower_bound = rel.lower_bound * units;
    sdp_status = rel.status;
    // The candidates polished during the solve, plus (when the solve did not stop on a
    // certificate) those of the final moment matrix.
    minima = rel.minima;
    if (!rel.stopped_early) {
      const detail::Candidates cand = detail::candidate_minimisers(rel.moments);
      for (int k = 0; k < cand.count; ++k) minima.add_polished(cost.quartic, cand.q[k]);
    }
  }
  const bool relaxation_certifies =
      minima.count > 0 && minima.best() * units - res.lower_bound <= tolerance(minima.best() * units);

  // Algorithm 2 (slices; auto when the relaxation does not certify): an upper bound that
  // converges to the minimum; the best slice points are polished on S^3.
  bool ran_slices = false;
  const auto run_slices = [&] {
    detail::SliceOptions so;
    so.n_slices = std::max(options.n_slices, 2);
    so.num_threads = options.num_threads;
    so.sdp = options.sdp;
    const detail::SliceResult sr = detail::solve_slices(cost.quartic, so);
    res.slice_iterations = sr.total_iterations;
    res.n_slices = sr.n_slices;
    ran_slices = true;
    add_best_slice_points(cost.quartic, sr, minima);
    res.slice_bound = sr.upper_bound * units;
  };
  if (options.method == Method::kSlices || (options.method == Method::kAuto && !relaxation_certifies))
    run_slices();

  // Three points: the P3P solutions are all the exact minima in front of the camera; add them
  // so that every pose attaining the optimum is reported (and the status says if several do).
  if (res.n_points == 3) {
    const Eigen::Matrix3d X3 = points3d, U3 = bearings;
    for (const Pose& p : p3p(X3, U3)) minima.add_polished(cost.quartic, detail::rotation_to_quaternion(p.R));
  }

  // The minima as poses, ranked by Eq. (1); planar scenes get the mirror twin of every minimum.
  double model_error = 0.0;
  const auto collect = [&] {
    if (cost.planar) {
      const int found = minima.count;
      for (int k = 0; k < found; ++k) {
        const Eigen::Matrix3d Rt =
            twin_rotation(detail::quaternion_to_rotation(minima.q[k]), cost.plane_normal);
        minima.add_polished(cost.quartic, detail::rotation_to_quaternion(Rt));
      }
    }
    res.solutions.clear();
    res.solutions.reserve(minima.count);
    model_error = 0.0;
    for (int k = 0; k < minima.count; ++k) {
      Solution s;
      s.q = minima.q[k];
      s.R = detail::quaternion_to_rotation(s.q);
      s.t = cost.translation(s.R);
      s.cost = detail::eq1_cost(cost, s.R, s.t, points3d, bearings, weights, &s.n_positive_depth);
      // The quartic is built once from sums; if rounding made it disagree with Eq. (1)
      // evaluated directly, no certificate can be trusted (seen with nearly parallel bearings).
      model_error = std::max(model_error, std::abs(s.cost - minima.value[k] * units));
      res.solutions.push_back(s);
    }
    std::sort(res.solutions.begin(), res.solutions.end(),
              [](const Solution& a, const Solution& b) { return a.cost < b.cost; });
  };
  collect();
  // auto, slices: when the lowest minimum puts most points behind the camera (Eq. (1) ignores
  // the sign of depth), the pose wanted is the lowest minimum in front, which the candidates
  // found so far need not include (the slice minima crowd into the lowest basin): search the
  // other minima with the slices and Newton polish from the 60 starts of the 600-cell.
  const auto behind = [&](const Solution& s) { return 2 * s.n_positive_depth <= res.n_points; };
  if ((options.method == Method::kAuto || options.method == Method::kSlices) &&
      behind(res.solutions.front())) {
    if (!ran_slices) run_slices();
    for (const Eigen::Vector4d& q0 : cell600_starts()) minima.add_polished(cost.quartic, q0);
    collect();
  }

  // Among the minima that tie with the best, keep the one with most points in front.
  const double best_cost = res.solutions.front().cost;
  const auto ties = [&](const Solution& s) { return s.cost <= best_cost + tolerance(best_cost); };
  const Solution* best = &res.solutions.front();
  int in_front_ties = 0;
  for (const Solution& s : res.solutions) {
    if (!ties(s)) continue;
    if (s.n_positive_depth > best->n_positive_depth) best = &s;
    if (2 * s.n_positive_depth > res.n_points) ++in_front_ties;
  }
  // The lowest minimum found (the global minimum when the bound closes) has most points behind
  // the camera (noise on near-planar scenes can do that): return the best minimum in front of
  // the camera instead, uncertified, and say so in the status.
  const bool global_min_behind = behind(*best);
  if (global_min_behind) {
    for (const Solution& s : res.solutions)  // sorted by cost
      if (!behind(s)) {
        best = &s;
        break;
      }
  }
  res.R = best->R;
  res.t = best->t;
  res.q = best->q;
  res.cost = best->cost;
  res.n_positive_depth = best->n_positive_depth;
  // An upper bound on the global minimum: the lowest cost found (whatever pose is returned).
  res.upper_bound = ran_slices ? std::min(res.slice_bound, best_cost) : best_cost;
  res.gap = res.cost - res.lower_bound;
  res.rel_gap = res.gap / std::max({res.cost, 1e-12 * res.cost_scale, std::numeric_limits<double>::min()});

  // The bound is rigorous whatever the solver's state, so the certificate only asks the gap;
  // it is withheld when the optimum is not a unique pose in front of the camera.
  const bool model_ok =
      model_error <= tolerance(best_cost) && res.lower_bound <= best_cost + tolerance(best_cost);
  if (!model_ok) {
    // The bound holds for the rounded quartic, not provably for Eq. (1): report none.
    res.lower_bound = -std::numeric_limits<double>::infinity();
  } else {
    res.lower_bound -= model_error;  // widen by the rounding seen between the two evaluations
  }
  res.gap = res.cost - res.lower_bound;
  res.rel_gap = res.gap / std::max({res.cost, 1e-12 * res.cost_scale, std::numeric_limits<double>::min()});
  const bool bound_closes = model_ok && std::isfinite(res.gap) && res.gap <= tolerance(res.cost);
  if (!model_ok) {
    res.status = Status::kNumericalError;
  } else if (global_min_behind) {
    res.status = Status::kBehindCamera;
  } else if (bound_closes && in_front_ties > 1) {
    res.status = Status::kMultipleMinima;
  } else if (bound_closes) {
    res.status = Status::kCertified;
    res.certified = true;
  } else if (options.method == Method::kSlices) {
    res.status = Status::kUpperBound;
  } else if (ran_slices && sdp_status == detail::SdpStatus::kConverged) {
    res.status = Status::kBestFound;
  } else {
    switch (sdp_status) {
      case detail::SdpStatus::kConverged: res.status = Status::kNotCertified; break;
      case detail::SdpStatus::kMaxIterations: res.status = Status::kMaxIterations; break;
      default: res.status = Status::kNumericalError;
    }
  }
  return res;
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
