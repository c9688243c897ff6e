// The front door's stages (solve_problem in src/solve_pnp.cc composes them, for every geometry):
//
//   inputs -> cost_stage -> bound_stage -> slices_stage, minimal solver (candidate minima)
//          -> rank_stage -> choice_stage (cheirality, ties) -> in front / wedges
//          -> decide_status (status.h)
//
// Each stage is a function with a small input and output struct. The stages see only the
// quartic, the candidates and a Problem (below): what differs between a central camera and a
// rig. The status is decided in one place, decide_status in src/status.cc, from the stages'
// outputs only.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include "geometry/cost.h"
#include "geometry/generalized_cost.h"
#include "sos/relaxation.h"
#include "sos/slices.h"
#include "sospnp/batch.h"
#include "sospnp/camera.h"
#include "sospnp/types.h"

namespace sospnp::detail {

Eigen::Matrix3d twin_rotation(const Eigen::Matrix3d& R, const Eigen::Vector3d& n);

// Polish the lowest distinct slice minima (up to 4, at least 0.1 rad apart) on S^3.
void add_best_slice_points(const Quartic4& p4, const SliceResult& sr, Minima& minima);

// ---- Stage: the cost of Eq. (1), t eliminated (geometry/cost.h) ------------------------------
struct CostStage {
  Cost cost;
  double units = 1;       // normalised quartic -> Eq. (1) in input units
  double cost_scale = 0;  // mean of Eq. (1) over all rotations
  bool degenerate = false;
  // A start for bound_stage's certify-first Newton in place of the linear estimate
  // (solve_generalized_pnp: geometry/generalized_cost.h); unused unless has_start.
  bool has_start = false;
  Eigen::Vector4d start = Eigen::Vector4d(1, 0, 0, 0);
};

CostStage cost_stage(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                     const Eigen::Ref<const Eigen::VectorXd>& weights);

// The rules of degeneracy of a central cost (all bearings parallel, all points coincident or on
// one line, P zero or not finite); fixed_about_line: a prior fixes the rotation about the
// points' line, so collinear points are not degenerate.
bool degenerate_cost(const CostStage& cs, bool fixed_about_line = false);

// A gravity prior (geometry/gravity_prior.h) added to the stage's cost (P, quartic, units,
// cost_scale); no-op for weight 0. degenerate is left as it was.
void gravity_stage(CostStage& cs, const GravityPrior& gravity);

// The certificate tolerance of SolveOptions: abs * cost_scale + rel * cost (input units).
struct Tolerance {
  double abs = 0, rel = 0;
  double operator()(double c) const { return abs + rel * c; }
};

// ---- Stage: the lower bound (Algorithm 1 or the Lasserre baseline) ---------------------------
struct BoundStage {
  double lower_bound = -std::numeric_limits<double>::infinity();  // input units, rigorous
  double gamma = std::nan("");
  int iterations = 0;
  SdpStatus sdp_status = SdpStatus::kConverged;
  bool certifies = false;  // the bound closes on the best minimum it found
};

// Fills `minima` with the candidates polished during the solve and, when it did not stop on a
// certificate, those of the final moment matrix.
BoundStage bound_stage(const CostStage& cs, const SolveOptions& options, const Tolerance& tolerance,
                       Minima& minima);

// ---- Stage: candidate minima (slices, P3P, planar twins, starts in front) --------------------
struct SliceStage {
  bool ran = false;
  double bound = std::nan("");  // Algorithm 2's raw value, input units
  int iterations = 0;
  int n_slices = 0;
};

// Algorithm 2: an upper bound that converges to the minimum; its best points are polished.
void slices_stage(const CostStage& cs, const SolveOptions& options, Minima& minima, SliceStage& out);

// Three points: the P3P solutions are all the exact minima in front of the camera; adding them
// reports every pose attaining the optimum (and the status says if several do).
void p3p_stage(const CostStage& cs, const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
               const Eigen::Ref<const Eigen::Matrix3Xd>& bearings, Minima& minima);

// A minimal sample with a gravity prior (two blocks, points or lines, and the vertical: six
// equations) has no minimal solver here: Newton from the 600-cell's 60 starts, so that the
// several poses tying at E = 0 are found (the relaxation's moments give one). blocks: the items
// of positive weight. Returns whether it applied (a prior and two blocks).
bool prior_minimal_stage(const CostStage& cs, int blocks, Minima& minima);

// The minima as poses ranked by Eq. (1); planar scenes get the mirror twin of every minimum
// first (added to `minima`).
struct Ranking {
  std::vector<Solution> solutions;  // sorted by cost
  // The quartic is built once from sums; if rounding made it disagree with Eq. (1) evaluated
  // directly, no certificate can be trusted (seen with nearly parallel bearings).
  double model_error = 0;
};

struct Problem;
Ranking rank_stage(const Problem& problem, Minima& minima);

// The minima as PnPResult::solutions: `pose` (into `solutions`) first, then the others by
// increasing cost, each kept only if distinct from every one kept before it. Two minima are the
// same when their rotations are within kSameRotation rad (|R_a - R_b|_F < 2 sqrt(2) sin(angle / 2)),
// their costs within kSameCost * max(cost_a, cost_b, cost_scale) and their counts of points in
// front equal. In place (no allocation).
constexpr double kSameRotation = 1e-9;
constexpr double kSameCost = 1e-12;
void distinct_minima(std::vector<Solution>& solutions, const Solution* pose, double cost_scale);

inline bool behind(const Solution& s, int n_points) { return 2 * s.n_positive_depth <= n_points; }

// ---- Stage: the choice of the pose (cheirality, ties) ----------------------------------------
struct Choice {
  const Solution* pose = nullptr;  // into Ranking::solutions
  double best_cost = 0;            // the lowest cost found, whatever pose is returned
  int in_front_ties = 0;           // minima in front of the camera that tie with the best
  bool global_min_behind = false;  // the lowest minimum found has most points behind
};

// Among the minima that tie with the best, the one with most points in front. When the lowest
// minimum found (the global one when the bound closes) has most points behind the camera
// (noise on near-planar scenes can do that), the best minimum in front instead.
Choice choice_stage(const Ranking& ranking, int n_points, const Tolerance& tolerance);

// ---- Stage: wedge branch and bound (auto, where Algorithm 1's bound does not close) ----------
struct WedgeStage {
  bool ran = false;
  bool closed = false;  // the lowest minimum found is proven global (to tolerance)
  double lower_bound = -std::numeric_limits<double>::infinity();  // input units, rigorous, all poses
  int n_sdps = 0;
  int iterations = 0;
};

// Adds the wedges' polished candidates to `minima` (rank again afterwards).
WedgeStage wedge_stage(const CostStage& cs, const SolveOptions& options, Minima& minima);

// ---- Stage: the certified pose in front of the camera (auto, global minimum behind) -----------
// The claim (docs/in_front.md): when closed, no pose (R, t) with every depth >= 0 has a lower
// Eq. (1) than `pose`, up to the tolerance (the translation free, not only t = T(R)).

// A depth below this times the RMS distance of the points from the camera centre(s): the pose is
// on the edge of the poses in front (Status::kDepthNearZero), not a useful one.
constexpr double kDepthNearZero = 1e-6;

struct InFrontStage {
  bool ran = false;
  bool closed = false;  // `pose` is proven the minimum over ALL poses (R, t) with every depth >= 0
  // input units, rigorous: min over the poses with every depth >= 0 >= lower_bound
  double lower_bound = -std::numeric_limits<double>::infinity();
  int n_sdps = 0;
  int iterations = 0;
  int n_constraints = 0;
  Solution pose;  // the best pose found with every depth >= 0 (t = T(R); when found)
  bool found = false;
  double min_depth = std::nan("");  // the least depth u_i^T (R X_i + t - c_i) at `pose` (unit u_i)
  bool depth_near_zero = false;     // min_depth < kDepthNearZero * the points' RMS distance
};

// The in-front bound on the given depth forms (one per point; geometry/cost.h, with origins
// geometry/generalized_cost.h) with the translation free: the bearings (rig frame) give the
// depths' translation coefficients and, with the weights, Eq. (1)'s translation block. Sets
// pose.q and pose.R only (translation and cost are the caller's geometry).
InFrontStage in_front_bound(const CostStage& cs, const std::vector<Eigen::Matrix4d>& depths,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, const Ranking& ranking,
                            const SolveOptions& options);

// The same with the depths' translation coefficients given (shifts: unit vectors, depth i =
// scale (q^T M_i q + shifts_i^T s')) and Eq. (1)'s translation block Q_sum (input units: E(R, t)
// = E(R, T(R)) + (t - T)^T Q_sum (t - T)); for residual blocks other than bearings' (lines).
InFrontStage in_front_bound(const CostStage& cs, const std::vector<Eigen::Matrix4d>& depths,
                            const std::vector<Eigen::Vector3d>& shifts, const Eigen::Matrix3d& Q_sum,
                            const Ranking& ranking, const SolveOptions& options);

// Sets min_depth and depth_near_zero of a found pose (pose.R, pose.t set); origins: the rays'
// centres (3 x n), or 3 x 0 for one camera at the origin.
void mark_depth_near_zero(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                          const Eigen::Ref<const Eigen::Matrix3Xd>& origins, InFrontStage& out);

// start: the minimiser behind the camera (ranking's best); the ranked minima with every point
// in front are the first upper bounds.
InFrontStage in_front_stage(const CostStage& cs, const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, const Ranking& ranking,
                            const SolveOptions& options);

PnPResult degenerate_result(const CostStage& cs, int n_points);

// ---- The problem: what differs between the geometries ----------------------------------------
// A problem is a set of residual blocks linear in (R, t) (a point with its bearing; with a ray
// origin for a rig), summed into the quartic of its CostStage (the central SIMD pass,
// build_cost, or the rig pass, build_generalized_cost: the front doors build it). Every stage
// from there on is the same code; a geometry supplies only the pose of a rotation (translation,
// Eq. (1) evaluated directly, depths), its minimal solver and its in-front bound (its depth
// forms). solve_pnp.cc and solve_generalized_pnp.cc hold the two instances.
struct Problem {
  const CostStage& cs;
  int n_points = 0;
  Problem(const CostStage& cost_stage, int n) : cs(cost_stage), n_points(n) {}
  virtual ~Problem() = default;
  // s.q and s.R given: s.t = t(R), s.cost = Eq. (1) at (R, t) evaluated directly, and the points
  // in front (u_i^T x_i > 0).
  virtual void evaluate(Solution& s) const = 0;
  // The minimal solver (three points: P3P, gP3P): its poses, polished, into `minima`.
  virtual void minimal_minima(Minima& minima) const = 0;
  // The certified pose in front (in_front_stage with this geometry's depth forms).
  virtual InFrontStage in_front(const Ranking& ranking, const SolveOptions& options) const = 0;
};

// The one front door: the stages above on `problem`, the status, the result.
PnPResult solve_problem(const Problem& problem, const SolveOptions& options);

// The counts and the weights of a solve (origins: null for a central camera).
void check_counts(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::VectorXd>& weights,
                  const Eigen::Ref<const Eigen::Matrix3Xd>* origins, int min_points = 3);

// The values, checked exactly where the cost's pass saw a bad one (Cost::values_checked): throws
// InvalidInput naming the argument.
void check_values(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                  const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                  const Eigen::Ref<const Eigen::Matrix3Xd>* origins);

// The counts, weights and values of a points-and-lines solve (throws InvalidInput naming the
// argument): points X with bearings U (and ray origins C for a rig), lines L (two points each)
// with plane normals N (and, for a rig, the camera centres D and axes A; A may have no columns:
// all z). C, D, A: null for the central camera.
void check_pnpl_input(const Eigen::Ref<const Eigen::Matrix3Xd>& X,
                      const Eigen::Ref<const Eigen::Matrix3Xd>& U,
                      const Eigen::Ref<const Eigen::Matrix3Xd>* C,
                      const Eigen::Ref<const Eigen::Matrix3Xd>& L,
                      const Eigen::Ref<const Eigen::Matrix3Xd>& N,
                      const Eigen::Ref<const Eigen::Matrix3Xd>* D,
                      const Eigen::Ref<const Eigen::Matrix3Xd>* A, const Eigen::Ref<const Eigen::VectorXd>& w,
                      const Eigen::Ref<const Eigen::VectorXd>& v);
// The items that count: weights > 0 (w empty: all n).
int count_positive(const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::Index n);

// ---- The batch runner (batch.cc): problems 0..m-1 of CSR offsets over a pool of threads -------
// solve_one(i, begin, n, scratch): problem i, rows begin .. begin + n - 1 (scratch: a per-thread
// buffer). Checks the offsets (throws InvalidInput); a problem that throws gets its status
// (InvalidInput: kInvalidInput, anything else: kNumericalError) and a NaN pose.
using BatchSolve = std::function<PnPResult(int64_t i, int64_t begin, int64_t n, Eigen::Matrix3Xd& scratch)>;
void check_offsets(const int64_t* offsets, int64_t m);
// The pinhole cameras of a batch's K (n_K row-major 3x3 matrices: one, or one per problem of m),
// each checked once, before any solve: a bad K is a mistake in the call, not a property of one
// problem, so it throws InvalidInput. None when the batch has bearings.
std::vector<Camera> batch_cameras(const double* K, int64_t n_K, int64_t m, bool bearings);
void run_batch(const int64_t* offsets, int64_t m, int num_threads, const BatchSolve& solve_one,
               const BatchOutputView& out);

}  // namespace sospnp::detail
