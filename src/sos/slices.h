// Algorithm 2 of Keren, Osadchy, Shahar (Sensors 2023, Sections 4-5), as corrected in
// docs/slices.md: minimise the quaternary quartic p4 over a family of great 2-spheres
// ("slices") of S^3. On each slice p4 restricts to a ternary quartic, whose minimum over S^2
// equals its 6x6 SOS bound exactly (Hilbert 1888: every non-negative ternary quartic is a sum of
// squares), so each slice is solved exactly (up to solver tolerance) by a 7-variable SDP.
//
// Slices. Every slice contains the (q0, q1) = (w, x) plane; it is fixed by a unit direction
// d = (d2, d3) in the (q2, q3) = (y, z) plane and parametrised isometrically by s in S^2:
//
//   q = T s = (s0, s1, d2 s2, d3 s2),    T = [e0 e1 (0, 0, d2, d3)] (4x3, orthonormal columns).
//
// The paper's two families are d = (1, beta)/sqrt(1+beta^2) (family A: q3 = beta q2) and
// d = (beta, 1)/sqrt(1+beta^2) (family B: q2 = beta q3). Writing d = (cos th, sin th), th in
// [0, pi), covers all great 2-spheres through the (q0, q1) plane once each (th and th + pi
// give the same slice). The largest geodesic distance from a point of S^3 to the union of the
// slices is half the largest circular gap between consecutive angles (mod pi): see
// covering_radius(). Two grids, both with exactly `n_slices` slices counted as SDPs solved:
//
//   * SliceGrid::kAngle (default): th_k = k pi / N, k = 0..N-1 (docs/slices.md). Covering radius
//     pi / (2N); no slice is repeated. Slices with th in [-pi/4, pi/4] are family A with
//     beta = tan th, the others family B with beta = cot th.
//   * SliceGrid::kBeta (the paper's): m = floor(N/2) betas per family, beta_k = -1 + 2k/(m-1),
//     2m slices in all (m >= 2). Family A in increasing beta, then family B in decreasing beta,
//     so that consecutive slices are neighbours (the order runs th from -pi/4 to 3pi/4). The
//     beta = +-1 slices of the two families coincide (q2 = q3, q2 = -q3), so 2 of the 2m SDPs
//     are repeats. Covering radius about atan(2/(m-1))/2 ~ 2/N, worse than pi/(2N).
//
// Error (docs/slices.md): 0 <= min over slices - min p4 <= 4 (max p4 - min p4) r^2, r the
// covering radius: O(1/N^2).
//
// Each slice SDP (image form, as Algorithm 1 at 10x10, relaxation.cc):
//   max gamma  s.t.  G3 - gamma H3 + sum_{k<6} lambda_k N3_k  PSD,
// with G3 = M^T G M the Gram matrix of p3(s) = p4(T s) (v4(T s) = M v3(s), M 10x6). Cold start:
// primal X0 = the S^2 sphere moments (Basis3::centre), dual y0 = (gamma, lambda) = (-1, 0),
// strictly feasible because G3 is PSD whenever G is (the cost's G0 is). The slice minimiser
// comes from the top eigenvector(s) of the 3x3 second moments of the optimal moment matrix X,
// polished by Newton on S^2, and mapped back to S^3; p4 there is an upper bound on min p4.
//
// Warm start (the paper's "method 2"): slice k+1 starts from slice k's final iterates pulled
// towards the cold start: X0 = (1 - t) X_k + t C3 (still primal feasible: both satisfy
// <H3, X> = 1, <N3_k, X> = 0), y0 = (1 - t) y_k + t (-1, 0). S(y0) = (1 - t) S_{k+1}(y_k) +
// t (G3 + H3) is positive definite for t large enough; it is checked by a Cholesky
// factorisation, and on failure the slice cold-starts. t = SliceOptions::warm_theta.
// A warm start that does not converge is retried cold (both runs' iterations are counted).
// Measured, 100 slices, angle grid, with the earlier chunks of 8 slices (13 of the 100 cold):
//   20 instances as in the tests (n = 6..15, noise 0-2 px, some planar): cold 14.3 iterations
//   per slice; warm t = 0.3: 13.0, 0.1: 9.9, 0.03: 9.2, 0.01: 9.8, 0.003: 11.3 (small t:
//   more warm starts rejected -> cold fallbacks);
//   10 easier instances (identity pose, n = 10): cold 10.4; t = 0.1: 7.5, 0.03: 7.4, 0.01: 6.6.
// Default t = 0.03 (about 35% fewer iterations than cold). Two alternatives were worse: keeping
// y_k and lowering only gamma until S is positive definite (7.3-9.7 on the easier set), and
// warm-starting from an earlier, better-centred iterate of slice k (<X, S> <= 1e-2..1e-6):
// 9.3-9.9 on the first set.
//
// Certify-first (SliceOptions::fast_certificate, the default): the minimum of a slice is found
// by Newton on S^2 and proven by a certificate (certify_slice), with no interior-point iteration
// on most slices:
//   * Newton starts from the minimiser extrapolated from the two previous slices of the chain;
//     the first slice of a chain starts from slice_start's eigenvector heuristic.
//   * The certificate is searched on the face of the slice's Gram spectrahedron at that point
//     (face_certificate.h: a 5x5 LMI in three multipliers), from the previous slice's
//     multipliers (consecutive slices are close, so their certificates are too), or from the
//     closed form of certificate.h at a chain start. After a slice certified by the interior-
//     point method, the next one first tries the projection of its Gram matrix (certificate.h).
//   * Where the face search proves nothing, Newton has found a local minimum that is not the
//     slice's (the slice minimum moved to another basin): Newton restarts from the five
//     candidates of slice_starts, and the first point found lower is certified the same way.
//   * Only a slice that none of these certifies runs the interior-point method, from the cold
//     start, trying the same certificate after every iteration; else to convergence.
// Measured (bench_slices, `bench/results/slices.md`; n = 10, 100 slices): no interior-point
// iteration at all on the benchmark instances, against 8.3 iterations per slice warm-started and
// 14.1 cold with the interior-point method alone. The face search replaced the closed form as
// the certificate of chain starts and of slices whose projection failed: those had run the
// interior-point method (13 of 100 slices on the tests' 20 instances with 8 chains), which took
// about 45% of the time. Development figures (callgrind instruction counts over 20 of the tests'
// instances, a harness that is not kept): 2.0M instructions per 100-slice sweep before, 1.05M
// after, with Newton's Hessian form (quartic.h) and the face start from the previous slice.
// Tried and dropped, because slower: the projection before the face search inside chains (5%
// more instructions), centring each certificate within its face (a full Newton centring per
// slice doubled the cost of a slice), and, earlier, a 5x5 SDP over the three free multipliers
// solved by the general interior-point solver (as slow as the fallback it replaced).
//
// Parallelism and determinism: the slices are cut into kSliceChunks = 4 fixed contiguous chains
// (slice_chunk_length(n) slices each: 25 at n = 100), independent of the thread count. The
// first slice of each chain cold-starts, the rest warm-start from their predecessor in the
// chain. Threads take whole chains; each slice's result depends only on its chain, and the best
// slice is picked in slice order (first of equal values), so every result is bit-identical for
// any num_threads. Four chains: a chain start is the most expensive slice (heuristic start,
// face search from the closed form), and four keep two threads evenly busy; eight cost 7% more
// instructions. The threads come from a persistent pool (thread_pool.h): threads started per
// call cost about what the second thread saved.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <utility>
#include <vector>

#include "sos/quartic.h"
#include "sos/sdp.h"
#include "sospnp/types.h"

namespace sospnp::detail {

enum class SliceGrid {
  kAngle,  // th_k = k pi / N: N distinct slices, covering radius pi / (2N)
  kBeta,   // the paper's: N/2 betas in [-1, 1] per family (two repeated slices)
};

constexpr int kSliceChunks = 4;  // warm-start chains (units of thread work), whatever the thread count

// Slices per chain: the n slices cut into at most kSliceChunks contiguous chunks.
inline int slice_chunk_length(int n) { return std::max(1, (n + kSliceChunks - 1) / kSliceChunks); }

struct SliceOptions {
  int n_slices = 100;      // SDPs solved (kBeta: rounded down to even)
  bool warm_start = true;  // warm-start each slice from the previous one within its chain
  int num_threads = 0;     // 0: std::thread::hardware_concurrency()
  SdpOptions sdp;
  SliceGrid grid = SliceGrid::kAngle;
  double warm_theta = 0.03;  // weight of the cold start in the warm-start convex combination
  // Certify-first (above): Newton on the slice from the previous slices' minimisers (a chain's
  // first slice: slice_start's heuristic), certified on the face of the Gram spectrahedron
  // (face_certificate.h); the interior-point method runs only where that does not close.
  bool fast_certificate = true;
};

struct SliceResult {
  Eigen::Vector4d q_best = Eigen::Vector4d(1, 0, 0, 0);
  double upper_bound = 0;    // p4 at q_best, normalised units (>= min p4 on S^3)
  int total_iterations = 0;  // interior-point iterations over all slices
  int n_slices = 0;
  // per slice, in slice order: p4 at the polished slice minimiser, and that point on S^3
  std::vector<std::pair<double, Eigen::Vector4d>> slice_minima;
  // per slice: the SDP's optimal gamma (the slice minimum up to solver tolerance)
  std::vector<double> slice_gamma;
  // per slice: interior-point iterations, and whether the warm start was used
  std::vector<int> slice_iterations;
  std::vector<bool> slice_warm;
  double covering_radius = 0;  // of the grid used
};

// Unit directions (d2, d3) of the slices, in slice order.
std::vector<Eigen::Vector2d> slice_directions(int n_slices, SliceGrid grid);

// Largest geodesic distance from S^3 to the union of the slices with these directions.
double covering_radius(const std::vector<Eigen::Vector2d>& dirs);

// q = T s for the slice with direction d.
Eigen::Matrix<double, 4, 3> slice_embedding(const Eigen::Vector2d& d);

// The 10x6 matrix M with v4(T s) = M v3(s) for every s (v4, v3 the quadratic monomial vectors
// of FormBasis<4>, FormBasis<3>).
Eigen::Matrix<double, 10, 6> quadratic_lift(const Eigen::Matrix<double, 4, 3>& T);

// p3(s) = p4(T s), Gram M^T G M.
Quartic3 restrict_quartic(const Quartic4& p4, const Eigen::Matrix<double, 4, 3>& T);

// One slice SDP and its extracted, polished minimiser.
struct SliceSdp {
  double gamma = 0;                              // SDP optimum: min of p3 over S^2 up to tolerance
  Eigen::Vector3d s = Eigen::Vector3d(1, 0, 0);  // polished minimiser on S^2
  double value = 0;                              // p3(s)
  Eigen::Matrix<double, 6, 6> X;                 // final primal (moment) iterate
  Eigen::Matrix<double, 7, 1> y;                 // final dual iterate (gamma, lambda)
  int iterations = 0;
  SdpStatus status = SdpStatus::kMaxIterations;
  bool warm = false;       // the warm start was accepted
  bool projected = false;  // certified by projection (no SDP iterations; X, y not set)
  // A Gram matrix of p3 - value |s|^4 (the certificate, or the final dual iterate shifted),
  // and p3's Gram matrix: the next slice's projection starts from their update.
  Eigen::Matrix<double, 6, 6> gram = Eigen::Matrix<double, 6, 6>::Zero(),
                              G = Eigen::Matrix<double, 6, 6>::Zero();
  // The certificate's face multipliers (face_certificate.h), when it came from there: the next
  // slice starts its face search from them.
  Eigen::Vector3d mu = Eigen::Vector3d::Zero();
  bool has_mu = false;
};

// A start for Newton on a slice: the minimiser of v^T G3 v / v^T H3 v over all v (the smallest
// generalised eigenvector), read as s s^T and reduced to its leading eigenvector.
Eigen::Vector3d slice_start(const Quartic3& p3);

// slice_start's candidates: the three eigenvectors of that 3x3 matrix (leading first), and the
// sum and difference of the leading two (normalised).
std::array<Eigen::Vector3d, 5> slice_starts(const Quartic3& p3);

// Certify-first for one slice: Newton on S^2 from `start`, then the face certificate
// (face_certificate.h) from prev's multipliers, or, when prev has none (an interior-point
// certificate), first the projection of prev's Gram matrix carried over (gram + p3.G - prev.G -
// (f - prev.value) H3, a Gram matrix of p3 - f |s|^4). search: where that proves nothing,
// restart Newton from slice_starts' candidates. True (and `out` filled, gamma = the certified
// slice minimum) when a certificate closes to within 1e-10 of the slice's scale.
bool certify_slice(const Quartic3& p3, const Eigen::Vector3d& start, const SliceSdp* prev, SliceSdp& out,
                   bool search = true);

// warm: previous slice's solution (nullptr for a cold start); theta as in SliceOptions.
// certify: on a cold start, try certify_slice after each iteration (the result then has
// projected = true and no X, y).
SliceSdp solve_slice(const Quartic3& p3, const SdpOptions& opt, const SliceSdp* warm = nullptr,
                     double theta = 0.03, bool certify = false);

SliceResult solve_slices(const Quartic4& p4, const SliceOptions& opt);

}  // namespace sospnp::detail
