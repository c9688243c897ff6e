// Public value types of sospnp: options, poses, results.
//
// Conventions (defined once, here):
//   * pose is world-to-camera: x_cam = R * X_world + t  (pycolmap: cam_from_world);
//   * camera frame is OpenCV's: x right, y down, z forward;
//   * quaternions are Hamilton, ordered (w, x, y, z), with R = R(q).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace sospnp {

enum class Method {
  kAuto,        // Algorithm 1; if it does not certify, Algorithm 2 + polish (the default)
  kRelaxation,  // Algorithm 1 only: 10x10 SOS relaxation + extraction + polish
  kSlices,      // Algorithm 2 only: minima on slices of S^3 (an upper bound) + polish
  kLasserre,    // baseline (NPnP, Jubran et al. 2022): the 15x15 degree-4 Lasserre relaxation
                // in place of Algorithm 1 (same bound, docs/gram.md), same extraction + polish
};

// Which SDP form of Algorithm 1 the interior-point solver works on (same bound, docs/gram.md).
enum class Formulation {
  kImage,   // 21 variables: Gram matrices of p4 - gamma |q|^4 parametrised by the kernel
  kMoment,  // 34 variables: the paper's moment ("dual") form
};

enum class Status {
  kCertified,       // cost - lower_bound within tolerance: the pose is a global minimum (of
                    // what, PnPResult::certificate says)
  kNotCertified,    // solved, but the bound does not prove global optimality
  kDegenerate,      // no unique pose: all bearings parallel, points coincident or collinear
  kMaxIterations,   // the SDP solver hit its iteration limit; bounds are the best known
  kNumericalError,  // the SDP solver broke down; bounds are the best known
  kInvalidInput,    // (batch only) this problem's input was rejected; see solve_pnp's errors
  kMultipleMinima,  // global optimum proven, but several poses in front of the camera attain it
  kBehindCamera,    // the lowest minimum found has most points behind the camera (it is the
                    // global minimum of Eq. (1) when lower_bound closes on it; not otherwise
                    // proven), and the pose in front was not proven optimal among the poses in
                    // front (auto tries: certificate kInFront). The pose returned, uncertified:
                    // the best pose found with every depth > 0 (auto), else the best minimum
                    // found with most points in front; lower_bound: the bound over all poses
                    // (docs/in_front.md)
  kBestFound,       // auto: the relaxation is not tight here and the wedge branch and bound ran
                    // out of its budget (SolveOptions::max_wedges) before closing; best pose of
                    // the slices + polish, with the best rigorous lower bound and the gap
  kUpperBound,      // slices: the cost is an upper bound on the minimum; no lower bound
  kDepthNearZero,   // as kBehindCamera, but the best pose found in front has a depth below 1e-6
                    // times the RMS distance of the points from the camera centre(s): on the edge
                    // of the poses in front, not a useful pose. Never certified
};

const char* status_name(Status s);

// Which proof a result carries (PnPResult::certificate): for a certified result, the proof
// that closed (kNone otherwise).
enum class Certificate {
  kNone,        // no proof
  kRelaxation,  // Algorithm 1 (10x10 SOS relaxation): the global minimum of Eq. (1) over all poses
  kWedges,      // auto, where Algorithm 1 is not tight: branch and bound over wedges of slices
                // (localized SOS bounds, docs/wedges.md): the global minimum of Eq. (1), all poses
  kInFront,     // auto, where Eq. (1)'s global minimum is behind the camera: the pose has
                // every depth u_i^T (R X_i + t) >= 0 and NO pose (R, t), t free, with every
                // depth >= 0 has a lower Eq. (1), up to the tolerance; lower_bound is the
                // rigorous bound over those poses (docs/in_front.md)
};

const char* certificate_name(Certificate c);

struct SdpOptions {
  int max_iterations = 50;
  // Stop when the duality gap <X, S> of the normalised problem falls below this.
  double gap_tolerance = 1e-12;
  // A breakdown (singular Schur matrix) once <X, S> is below this counts as converged: the
  // iterate is as accurate as double precision allows.
  double stall_tolerance = 1e-8;
  // Fraction of the step to the boundary of the PSD cone taken each iteration.
  double step_fraction = 0.98;
};

struct SolveOptions {
  Method method = Method::kAuto;
  Formulation formulation = Formulation::kImage;
  // Algorithm 2: number of slices (SDPs solved) and native threads for them (0: all cores).
  int n_slices = 100;
  int num_threads = 0;
  SdpOptions sdp;
  // certified iff gap <= abs_tolerance * cost_scale + rel_tolerance * cost,
  // cost_scale = mean of Eq. (1) over all rotations (the cost of a random pose).
  double certify_abs_tolerance = 1e-9;
  double certify_rel_tolerance = 1e-6;
  // Certify-first (relaxation, auto): polish the linear estimate by Newton on S^3 and certify it
  // by a projected dual certificate, in closed form or after the first interior-point
  // iterations (src/sos/certificate.h). False: run the interior-point method as the paper does
  // (candidates and certificate from its iterates only); the bound is rigorous either way.
  bool fast_certificate = true;
  // auto: SDPs at most in the wedge branch and bound that certifies where Algorithm 1 is not
  // tight (src/sos/wedges.h), and depth constraints at most in the in-front bound
  // (src/sos/depth_bound.h, docs/in_front.md: one SDP per constraint, then wedges with the
  // constraints within max_wedges SDPs).
  int max_wedges = 64;
  int max_depth_constraints = 7;
};

// A known vertical (docs/gravity.md), e.g. from an IMU: the term weight * |R world - camera|^2
// (world, camera normalised to unit length) added to the cost and certified with it. world:
// gravity (or any known direction) in the world frame, camera: the same direction measured in
// the camera frame; any non-zero length. weight >= 0; 0 (the default): no prior. The points'
// terms are squared object-space distances and the prior's a squared chord (2 - 2 cos angle,
// ~ angle^2): with unit point weights, weight = (d sigma_px / (f sigma_g))^2 weighs each term by
// its inverse variance (d a typical depth, f the focal length in pixels, sigma_px the pixel noise,
// sigma_g the prior's noise angle in radians).
struct GravityPrior {
  Eigen::Vector3d world = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d camera = Eigen::Vector3d::UnitZ();
  double weight = 0;
};

// A rigid transformation, world-to-camera: x_cam = R X + t.
struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

// One local minimum of Eq. (1) over rotations (t eliminated in closed form).
struct Solution {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);  // (w, x, y, z)
  double cost = 0.0;
  int n_positive_depth = 0;  // points with u_i^T (R X_i + t) > 0
};

struct PnPResult {
  // The chosen pose: the lowest-cost minimum, in front of the camera when a mirror twin ties.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);
  double cost = 0.0;         // Eq. (1) at (R, t), input units
  double gamma = 0.0;        // the SDP's objective value (input units), not rigorous
  double lower_bound = 0.0;  // rigorous: lower_bound <= global minimum of Eq. (1);
                             // -inf for method kSlices (no bound computed)
  double upper_bound = 0.0;  // lowest cost found (slices: also the raw slice values):
                             // an upper bound on the global minimum
  double slice_bound = 0.0;  // Algorithm 2's raw value: min of p4 over the slices before
                             // polish (input units); NaN when no slices ran
  double gap = 0.0;          // cost - lower_bound
  double rel_gap = 0.0;      // gap / max(cost, 1e-12 * cost_scale)
  double cost_scale = 0.0;   // mean of Eq. (1) over all rotations
  bool certified = false;
  Status status = Status::kNotCertified;
  Certificate certificate = Certificate::kNone;  // which proof closed (kNone unless certified)
  int n_sdps = 0;            // SDPs solved for the bound: Algorithm 1 (1, also when its certificate closed
                             // in closed form), wedges, in-front constraints; slices counted in n_slices
  int iterations = 0;        // interior-point iterations (Algorithm 1)
  int slice_iterations = 0;  // interior-point iterations over all slices (0 if none ran;
                             // most slices are certified without any)
  int n_slices = 0;          // slices solved by Algorithm 2 (0 if the slices did not run)
  int n_points = 0;
  int n_positive_depth = 0;  // points in front of the camera at (R, t)
  // The distinct minima found: solutions[0] is the pose returned (R, t, q, cost above), then the
  // others by increasing cost. Distinct: no two have rotations within 1e-9 rad, costs within
  // 1e-12 * max(cost_a, cost_b, cost_scale) and the same n_positive_depth (src/stages.h,
  // distinct_minima). The pose returned is the lowest-cost minimum unless a tie or the side of
  // the camera chose another (a twin with more points in front, kBehindCamera's pose in front):
  // then the lowest-cost one is among solutions[1:].
  std::vector<Solution> solutions;
};

}  // namespace sospnp
