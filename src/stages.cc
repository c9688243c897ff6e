// The front door's stages: see stages.h.
#include "stages.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "geometry/cost.h"
#include "geometry/gravity_prior.h"
#include "sos/cell600.h"
#include "sos/depth_bound.h"
#include "sos/lasserre.h"
#include "sos/wedges.h"
#include "sospnp/errors.h"
#include "sospnp/p3p.h"

namespace sospnp::detail {

Eigen::Matrix3d twin_rotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& n) {
  // X_cam -> -X_cam maps a planar scene's pose to R (2 n n^T - I): a rotation by pi about n.
  return R * (2.0 * n * n.transpose() - Eigen::Matrix3d::Identity());
}

void add_best_slice_points(const Quartic4& p4, const SliceResult& sr, Minima& minima) {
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

CostStage cost_stage(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                     const Eigen::Ref<const Eigen::VectorXd>& weights) {
  CostStage out{build_cost(points3d, bearings, weights)};
  const Cost& cost = out.cost;
  out.units = cost.to_input_units();
  out.cost_scale = (cost.quartic.G.cwiseProduct(Basis4::get().centre)).sum() * out.units;
  out.degenerate = degenerate_cost(out);
  return out;
}

bool degenerate_cost(const CostStage& cs, bool fixed_about_line) {
  // All bearings parallel, all points coincide or lie on one line: no unique pose exists.
  const Cost& cost = cs.cost;
  return !cost.translation_determined || (cost.collinear && !fixed_about_line) || !(cost.P.trace() > 0.5) ||
         !std::isfinite(cs.units);
}

void gravity_stage(CostStage& cs, const GravityPrior& gravity) {
  if (!(gravity.weight > 0)) return;
  add_gravity_prior(cs.cost, gravity);
  cs.units = cs.cost.to_input_units();
  cs.cost_scale = (cs.cost.quartic.G.cwiseProduct(Basis4::get().centre)).sum() * cs.units;
}

BoundStage bound_stage(const CostStage& cs, const SolveOptions& options, const Tolerance& tolerance,
                       Minima& minima) {
  BoundStage out;
  if (options.method == Method::kSlices) return out;
  const Cost& cost = cs.cost;
  const double mean_norm = cs.cost_scale / cs.units;
  CertifyTarget target{options.certify_abs_tolerance * mean_norm, options.certify_rel_tolerance};
  // Certify-first: a Newton polish of the linear estimate, certified in closed form (no SDP
  // iterations) when the bound closes; otherwise the interior-point method runs (certificate.h).
  Eigen::Vector4d start;
  if (options.fast_certificate) {
    start = cs.has_start ? cs.start : linear_rotation_estimate(cost);
    target.start = &start;
  } else {
    target.project = false;
  }
  if (cost.planar) target.twin_axis = &cost.plane_normal;
  const RelaxationOutput rel =
      options.method == Method::kLasserre
          ? to_relaxation_output(solve_lasserre(cost.quartic, options.sdp, &target))
          : solve_relaxation(cost.quartic, options.sdp, options.formulation, &target);
  out.iterations = rel.iterations;
  out.gamma = rel.gamma * cs.units;
  out.lower_bound = rel.lower_bound * cs.units;
  out.sdp_status = rel.status;
  minima = rel.minima;
  if (!rel.stopped_early) {
    const Candidates cand = candidate_minimisers(rel.moments);
    for (int k = 0; k < cand.count; ++k) minima.add_polished(cost.quartic, cand.q[k]);
  }
  out.certifies =
      minima.count > 0 && minima.best() * cs.units - out.lower_bound <= tolerance(minima.best() * cs.units);
  return out;
}

void slices_stage(const CostStage& cs, const SolveOptions& options, Minima& minima, SliceStage& out) {
  SliceOptions so;
  so.n_slices = std::max(options.n_slices, 2);
  so.num_threads = options.num_threads;
  so.sdp = options.sdp;
  const SliceResult sr = solve_slices(cs.cost.quartic, so);
  out.ran = true;
  out.iterations = sr.total_iterations;
  out.n_slices = sr.n_slices;
  out.bound = sr.upper_bound * cs.units;
  add_best_slice_points(cs.cost.quartic, sr, minima);
}

bool prior_minimal_stage(const CostStage& cs, int blocks, Minima& minima) {
  if (!(cs.cost.gravity_weight > 0) || blocks != 2) return false;
  for (const Eigen::Vector4d& q0 : cell600_starts()) minima.add_polished(cs.cost.quartic, q0);
  return true;
}

void p3p_stage(const CostStage& cs, const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
               const Eigen::Ref<const Eigen::Matrix3Xd>& bearings, Minima& minima) {
  if (points3d.cols() != 3) return;
  const Eigen::Matrix3d X3 = points3d, U3 = bearings;
  for (const Pose& p : p3p(X3, U3)) minima.add_polished(cs.cost.quartic, rotation_to_quaternion(p.R));
}

Ranking rank_stage(const Problem& problem, Minima& minima) {
  const Cost& cost = problem.cs.cost;
  // Planar scenes: the mirror twin of every minimum (a rig's cost clears `planar`: X_cam -> -X_cam
  // is a symmetry of one camera only).
  if (cost.planar) {
    const int found = minima.count;
    for (int k = 0; k < found; ++k) {
      const Eigen::Matrix3d Rt = twin_rotation(quaternion_to_rotation(minima.q[k]), cost.plane_normal);
      minima.add_polished(cost.quartic, rotation_to_quaternion(Rt));
    }
  }
  Ranking out;
  out.solutions.reserve(minima.count);
  for (int k = 0; k < minima.count; ++k) {
    Solution s;
    s.q = minima.q[k];
    s.R = quaternion_to_rotation(s.q);
    problem.evaluate(s);
    out.model_error = std::max(out.model_error, std::abs(s.cost - minima.value[k] * problem.cs.units));
    out.solutions.push_back(s);
  }
  std::sort(out.solutions.begin(), out.solutions.end(),
            [](const Solution& a, const Solution& b) { return a.cost < b.cost; });
  return out;
}

void distinct_minima(std::vector<Solution>& solutions, const Solution* pose, double cost_scale) {
  if (solutions.empty()) return;
  const auto first = solutions.begin() + (pose - solutions.data());
  std::rotate(solutions.begin(), first, first + 1);  // the others keep their order (by cost)
  const double same_r = 2 * std::sqrt(2.0) * std::sin(kSameRotation / 2);
  size_t kept = 1;
  for (size_t k = 1; k < solutions.size(); ++k) {
    const Solution& s = solutions[k];
    bool known = false;
    for (size_t j = 0; j < kept && !known; ++j) {
      const Solution& o = solutions[j];
      known = (s.R - o.R).norm() < same_r &&
              std::abs(s.cost - o.cost) <= kSameCost * std::max({s.cost, o.cost, cost_scale}) &&
              s.n_positive_depth == o.n_positive_depth;
    }
    if (!known) solutions[kept++] = s;
  }
  solutions.resize(kept);
}

Choice choice_stage(const Ranking& ranking, int n_points, const Tolerance& tolerance) {
  Choice out;
  const std::vector<Solution>& sols = ranking.solutions;
  out.best_cost = sols.front().cost;
  out.pose = &sols.front();
  for (const Solution& s : sols) {
    if (!(s.cost <= out.best_cost + tolerance(out.best_cost))) continue;
    if (s.n_positive_depth > out.pose->n_positive_depth) out.pose = &s;
    if (!behind(s, n_points)) ++out.in_front_ties;
  }
  out.global_min_behind = behind(*out.pose, n_points);
  if (out.global_min_behind) {
    for (const Solution& s : sols)  // sorted by cost
      if (!behind(s, n_points)) {
        out.pose = &s;
        break;
      }
  }
  return out;
}

WedgeStage wedge_stage(const CostStage& cs, const SolveOptions& options, Minima& minima) {
  WedgeStage out;
  out.ran = true;
  WedgeOptions wo;
  wo.max_wedges = options.max_wedges;
  wo.abs_tolerance = options.certify_abs_tolerance * cs.cost_scale / cs.units;
  wo.rel_tolerance = options.certify_rel_tolerance;
  wo.sdp = options.sdp;
  const WedgeBound wb = wedge_branch_and_bound(cs.cost.quartic, minima, wo);
  out.closed = wb.closed;
  out.lower_bound = wb.lower_bound * cs.units;
  out.n_sdps = wb.n_sdps;
  out.iterations = wb.iterations;
  return out;
}

InFrontStage in_front_bound(const CostStage& cs, const std::vector<Eigen::Matrix4d>& depths,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, const Ranking& ranking,
                            const SolveOptions& options) {
  // The depth of point i shifts along its unit bearing u_i; Eq. (1)'s translation block is
  // sum_i w_i (I - u_i u_i^T).
  const int n = static_cast<int>(depths.size());
  const bool weighted = weights.size() == bearings.cols();
  Eigen::Matrix3d Q = Eigen::Matrix3d::Zero();
  std::vector<Eigen::Vector3d> shifts;
  shifts.reserve(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d b = bearings.col(i);
    const Eigen::Vector3d u = (b / b.cwiseAbs().maxCoeff()).normalized();
    shifts.push_back(u);
    const double w = weighted ? weights[i] : 1.0;
    if (w > 0) Q += w * (Eigen::Matrix3d::Identity() - u * u.transpose());
  }
  return in_front_bound(cs, depths, shifts, Q, ranking, options);
}

InFrontStage in_front_bound(const CostStage& cs, const std::vector<Eigen::Matrix4d>& depths,
                            const std::vector<Eigen::Vector3d>& shifts, const Eigen::Matrix3d& Q_sum,
                            const Ranking& ranking, const SolveOptions& options) {
  InFrontStage out;
  out.ran = true;
  const int n = static_cast<int>(depths.size());
  std::vector<Eigen::Vector4d> front;
  for (const Solution& s : ranking.solutions)
    if (s.n_positive_depth == n) front.push_back(s.q);
  // The translation left free (docs/in_front.md): Eq. (1) = units (p4 + s'^T M s'), s' = (t -
  // T(R)) / scale in normalised units, M = scale^2 Q_sum / units; the depth of point i in
  // normalised units is q^T M_i q + shifts_i^T s'.
  const double s = cs.cost.scale;
  const Eigen::Matrix3d M_tt = (s * s / cs.units) * Q_sum;
  DepthBoundOptions dopt;
  dopt.max_constraints = options.max_depth_constraints;
  dopt.max_wedges = options.max_wedges;
  dopt.abs_tolerance = options.certify_abs_tolerance * cs.cost_scale / cs.units;
  dopt.rel_tolerance = options.certify_rel_tolerance;
  dopt.sdp = options.sdp;
  const DepthBound db =
      depth_bound(cs.cost.quartic, depths, shifts, M_tt, ranking.solutions.front().q, front, dopt);
  out.n_sdps = db.n_sdps;
  out.iterations = db.iterations;
  out.n_constraints = static_cast<int>(db.constraints.size());
  out.lower_bound = db.lower_bound * cs.units;
  if (db.found) {
    out.pose.q = db.q;
    out.pose.R = quaternion_to_rotation(db.q);
    out.found = true;
    out.closed = db.closed;
  }
  return out;
}

void mark_depth_near_zero(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& origins, InFrontStage& out) {
  if (!out.found) return;
  const Solution& s = out.pose;
  const int n = static_cast<int>(points3d.cols());
  const bool rig = origins.cols() == n;
  double dmin = std::numeric_limits<double>::infinity(), sq = 0;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d x = s.R * points3d.col(i) + s.t;
    if (rig) x -= origins.col(i);
    const Eigen::Vector3d b = bearings.col(i);
    dmin = std::min(dmin, (b / b.cwiseAbs().maxCoeff()).normalized().dot(x));
    sq += x.squaredNorm();
  }
  const double rms = std::sqrt(sq / std::max(n, 1));
  out.min_depth = dmin;
  out.depth_near_zero = !(dmin >= kDepthNearZero * rms);
}

InFrontStage in_front_stage(const CostStage& cs, const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, const Ranking& ranking,
                            const SolveOptions& options) {
  const Cost& cost = cs.cost;
  const int n = static_cast<int>(points3d.cols());
  std::vector<Eigen::Matrix4d> depths;
  depths.reserve(n);
  for (int i = 0; i < n; ++i) depths.push_back(depth_form(cost, points3d.col(i), bearings.col(i)));
  InFrontStage out = in_front_bound(cs, depths, bearings, weights, ranking, options);
  if (out.found) {
    // The proof is about depths >= 0; a depth of exactly 0 (rounding) is not counted positive.
    Solution& s = out.pose;
    s.t = cost.translation(s.R);
    s.cost = eq1_cost(cost, s.R, s.t, points3d, bearings, weights, &s.n_positive_depth);
    mark_depth_near_zero(points3d, bearings, Eigen::Matrix3Xd(3, 0), out);
  }
  return out;
}

namespace {

using Cols3 = Eigen::Ref<const Eigen::Matrix3Xd>;

void check_weight_vector(const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::Index n, const char* name) {
  if (w.size() == 0) return;
  if (w.size() != n)
    throw InvalidInput(std::string(name) + ": expected " + std::to_string(n) + " weights, got " +
                       std::to_string(w.size()));
  if (!w.allFinite() || (w.array() < 0).any())
    throw InvalidInput(std::string(name) + ": must be finite and non-negative");
}

// check_columns' value checks in passes without branches (allFinite branches at every value):
// every value finite and, nonzero, no column all zero. true: they pass; false: the ordered checks
// run (and throw). The columns' usual layout (3 x n contiguous) is one flat run of values
// (geometry/cost.h values_finite, in SIMD lanes).
bool columns_pass(const Cols3& a, bool nonzero) {
  if (a.outerStride() == 3)
    return values_finite(a.data(), 3 * a.cols()) && (!nonzero || columns_nonzero(a.data(), a.cols()));
  double fin = 0;  // x - x: 0 iff finite
  bool zero = false;
  for (Eigen::Index j = 0; j < a.cols(); ++j) {
    for (int r = 0; r < 3; ++r) fin += a(r, j) - a(r, j);
    zero |= nonzero & (a(0, j) == 0) & (a(1, j) == 0) & (a(2, j) == 0);
  }
  return fin == 0 && !zero;
}

// n columns of finite values (nonzero: and none all zero: a direction).
void check_columns(const Cols3& a, Eigen::Index n, const char* name, const char* noun, const char* per,
                   bool nonzero) {
  if (a.cols() != n)
    throw InvalidInput(std::string(name) + ": expected " + std::to_string(n) + " " + noun + " (" + per +
                       "), got " + std::to_string(a.cols()));
  if (columns_pass(a, nonzero)) return;
  if (!a.allFinite()) throw InvalidInput(std::string(name) + ": contains NaN or infinite values");
  if (nonzero)
    for (Eigen::Index i = 0; i < a.cols(); ++i)
      if (!(a.col(i).cwiseAbs().maxCoeff() > 0))
        throw InvalidInput(std::string(name) + ": column " + std::to_string(i) + " is zero");
}

}  // namespace

void check_counts(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::VectorXd>& weights,
                  const Eigen::Ref<const Eigen::Matrix3Xd>* origins, int min_points) {
  const auto n = points3d.cols();
  if (n < min_points)
    throw InvalidInput("points3d: need at least " + std::to_string(min_points) + " points" +
                       (origins ? " (rays)" : "") + ", got " + std::to_string(n));
  if (bearings.cols() != n)
    throw InvalidInput("bearings: expected " + std::to_string(n) + " bearings (one per point), got " +
                       std::to_string(bearings.cols()));
  if (origins && origins->cols() != n)
    throw InvalidInput("origins: expected " + std::to_string(n) + " origins (one per point), got " +
                       std::to_string(origins->cols()));
  if (weights.size() != 0) {
    check_weight_vector(weights, n, "weights");
    if (!(weights.sum() > 0)) throw InvalidInput("weights: all weights are zero");
  }
}

void check_pnpl_input(const Cols3& X, const Cols3& U, const Cols3* C, const Cols3& L, const Cols3& N,
                      const Cols3* D, const Cols3* A, const Eigen::Ref<const Eigen::VectorXd>& w,
                      const Eigen::Ref<const Eigen::VectorXd>& v) {
  const Eigen::Index n = X.cols(), m = N.cols();
  check_columns(X, n, "points3d", "points", "one per point", false);
  check_columns(U, n, "bearings", "bearings", "one per point", true);
  if (C) check_columns(*C, n, "origins", "origins", "one per point", false);
  check_columns(L, 2 * m, "lines3d", "points", "two per line normal", false);
  check_columns(N, m, "line_normals", "normals", "one per line", true);
  if (D) check_columns(*D, m, "line_origins", "origins", "one per line", false);
  if (A && A->cols() != 0) check_columns(*A, m, "line_axes", "axes", "one per line, or none", true);
  check_weight_vector(w, n, "weights");
  check_weight_vector(v, m, "line_weights");
  const double total = (w.size() ? w.sum() : double(n)) + (v.size() ? v.sum() : double(m));
  if (!(total > 0)) throw InvalidInput("weights: all weights are zero");
  bool equal = false;  // any line with two equal points: one pass, then the first one named
  if (L.outerStride() == 3) {
    equal = !pairs_distinct(L.data(), m);
  } else {
    for (Eigen::Index j = 0; j < m; ++j) {
      const double *p = L.col(2 * j).data(), *q = L.col(2 * j + 1).data();
      equal |= (p[0] == q[0]) & (p[1] == q[1]) & (p[2] == q[2]);
    }
  }
  if (!equal) return;
  for (Eigen::Index j = 0; j < m; ++j)
    if (L.col(2 * j) == L.col(2 * j + 1))
      throw InvalidInput("lines3d: line " + std::to_string(j) + " has two equal points");
}

int count_positive(const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::Index n) {
  return w.size() == 0 ? static_cast<int>(n) : static_cast<int>((w.array() > 0).count());
}

void check_values(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::Matrix3Xd>* origins) {
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!bearings.allFinite()) throw InvalidInput("bearings: contains NaN or infinite values");
  if (origins && !origins->allFinite()) throw InvalidInput("origins: contains NaN or infinite values");
  for (Eigen::Index i = 0; i < bearings.cols(); ++i)
    if (!(bearings.col(i).squaredNorm() > 0))
      throw InvalidInput("bearings: bearing " + std::to_string(i) + " is zero");
}

PnPResult degenerate_result(const CostStage& cs, int n_points) {
  PnPResult res;
  res.n_points = n_points;
  res.cost_scale = cs.cost_scale;
  res.status = Status::kDegenerate;
  res.R.setConstant(std::nan(""));
  res.t.setConstant(std::nan(""));
  res.q.setConstant(std::nan(""));
  res.cost = res.lower_bound = res.gap = res.rel_gap = std::nan("");
  res.gamma = 0;
  return res;
}

}  // namespace sospnp::detail
