// The status rules: see status.h.
#include "status.h"

#include <algorithm>
#include <cmath>
#include <limits>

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
    case Status::kDepthNearZero: return "depth_near_zero";
  }
  return "unknown";
}

const char* certificate_name(Certificate c) {
  switch (c) {
    case Certificate::kNone: return "none";
    case Certificate::kRelaxation: return "relaxation";
    case Certificate::kWedges: return "wedges";
    case Certificate::kInFront: return "in_front";
  }
  return "unknown";
}

namespace detail {

Verdict decide_status(Method method, const BoundStage& bound, const SliceStage& slices,
                      const Ranking& ranking, const Choice& choice, const Tolerance& tolerance,
                      const Proofs& proofs) {
  Verdict v;
  const double best_cost = choice.best_cost;
  const bool model_ok =
      ranking.model_error <= tolerance(best_cost) && bound.lower_bound <= best_cost + tolerance(best_cost);
  const WedgeStage* wedges = proofs.wedges && proofs.wedges->ran ? proofs.wedges : nullptr;
  const InFrontStage* in_front = proofs.in_front && proofs.in_front->ran ? proofs.in_front : nullptr;
  // The best rigorous bound over all poses: Algorithm 1's, or the wedges' where they ran.
  const double all_poses_bound =
      wedges ? std::max(bound.lower_bound, wedges->lower_bound) : bound.lower_bound;
  // Without model_ok the bound holds for the rounded quartic, not provably for Eq. (1).
  v.lower_bound = model_ok ? all_poses_bound - ranking.model_error : -std::numeric_limits<double>::infinity();
  const double cost = choice.pose->cost;
  const double gap = cost - v.lower_bound;
  const bool bound_closes = model_ok && std::isfinite(gap) && gap <= tolerance(cost);
  // The in-front proof: the pose returned has every depth >= 0 and the bound over ALL poses
  // (R, t) with every depth >= 0 (a relaxation of them: any subset of the depth constraints, the
  // translation free; docs/in_front.md) closes on it.
  const double front_bound = in_front ? in_front->lower_bound - ranking.model_error : 0;
  const bool front_closes = model_ok && in_front && in_front->closed &&
                            choice.pose->cost == in_front->pose.cost &&
                            choice.pose->cost - front_bound <= tolerance(choice.pose->cost);
  if (!model_ok) {
    v.status = Status::kNumericalError;
  } else if (front_closes) {
    v.status = Status::kCertified;
    v.certified = true;
    v.certificate = Certificate::kInFront;
    v.lower_bound = front_bound;
  } else if (choice.global_min_behind) {
    // The pose returned is the in-front stage's best (the call sites choose it when found).
    const bool edge = in_front && in_front->found && in_front->depth_near_zero &&
                      choice.pose->cost == in_front->pose.cost && choice.pose->q == in_front->pose.q;
    v.status = edge ? Status::kDepthNearZero : Status::kBehindCamera;
  } else if (bound_closes && choice.in_front_ties > 1) {
    v.status = Status::kMultipleMinima;
  } else if (bound_closes) {
    v.status = Status::kCertified;
    v.certified = true;
    const double rel_gap = cost - (bound.lower_bound - ranking.model_error);
    v.certificate = rel_gap <= tolerance(cost) || !wedges ? Certificate::kRelaxation : Certificate::kWedges;
  } else if (method == Method::kSlices) {
    v.status = Status::kUpperBound;
  } else if (slices.ran && bound.sdp_status == SdpStatus::kConverged) {
    v.status = Status::kBestFound;
  } else {
    switch (bound.sdp_status) {
      case SdpStatus::kConverged: v.status = Status::kNotCertified; break;
      case SdpStatus::kMaxIterations: v.status = Status::kMaxIterations; break;
      default: v.status = Status::kNumericalError;
    }
  }
  return v;
}

}  // namespace detail
}  // namespace sospnp
