// The status rules of a solve: which status (and which proof) the stages' outputs justify.
// The one place where a status is decided (src/solve_pnp.cc, src/solve_generalized_pnp.cc).
#pragma once

#include "stages.h"

namespace sospnp::detail {

struct Verdict {
  Status status = Status::kNotCertified;
  bool certified = false;
  Certificate certificate = Certificate::kNone;
  double lower_bound = 0;  // the bound as reported: widened by the model error, or -inf
};

// The proofs beyond Algorithm 1 that ran (null: none).
struct Proofs {
  const WedgeStage* wedges = nullptr;
  const InFrontStage* in_front = nullptr;  // when closed, choice.pose is its pose
};

// The bound is rigorous whatever the solver's state, so the certificate only asks the gap; it
// is withheld when the optimum is not a unique pose in front of the camera (unless the in-front
// bound proves the pose among the poses in front).
Verdict decide_status(Method method, const BoundStage& bound, const SliceStage& slices,
                      const Ranking& ranking, const Choice& choice, const Tolerance& tolerance,
                      const Proofs& proofs = Proofs{});

}  // namespace sospnp::detail
