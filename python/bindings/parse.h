// The one parser of each enumerated option of the bindings (method, formulation, loss): the
// values are checked by name in sospnp._validation first; a value that gets here anyway raises
// sospnp::InvalidInput (ValueError), the same type for every option.
#pragma once

#include <cstdint>
#include <string>

#include "sospnp/errors.h"
#include "sospnp/ransac.h"
#include "sospnp/refine.h"
#include "sospnp/types.h"

namespace sospnp_py {

inline sospnp::Method parse_method(const std::string& m) {
  if (m == "auto") return sospnp::Method::kAuto;
  if (m == "relaxation") return sospnp::Method::kRelaxation;
  if (m == "slices") return sospnp::Method::kSlices;
  if (m == "lasserre") return sospnp::Method::kLasserre;
  throw sospnp::InvalidInput("method: expected 'auto', 'relaxation', 'slices' or 'lasserre', got '" + m +
                             "'");
}

inline sospnp::Formulation parse_formulation(const std::string& f) {
  if (f == "image") return sospnp::Formulation::kImage;
  if (f == "moment") return sospnp::Formulation::kMoment;
  throw sospnp::InvalidInput("formulation: expected 'image' or 'moment', got '" + f + "'");
}

inline sospnp::Loss parse_loss(const std::string& s) {
  if (s == "none") return sospnp::Loss::kNone;
  if (s == "huber") return sospnp::Loss::kHuber;
  if (s == "cauchy") return sospnp::Loss::kCauchy;
  throw sospnp::InvalidInput("loss: expected 'none', 'huber' or 'cauchy', got '" + s + "'");
}

inline sospnp::RefineOptions refine_options(const std::string& loss, double loss_scale, int max_iterations) {
  sospnp::RefineOptions o;
  o.loss = parse_loss(loss);
  o.loss_scale = loss_scale;
  if (max_iterations < 1) throw sospnp::InvalidInput("max_iterations: must be >= 1");
  o.max_iterations = max_iterations;
  return o;
}

// The LO-RANSAC options of both bindings (central, rig): the certified re-solves take `solve`.
inline sospnp::RansacOptions ransac_options(double threshold, double confidence, int max_iterations,
                                            int min_iterations, uint64_t seed,
                                            const sospnp::SolveOptions& solve, bool refine,
                                            const std::string& loss, double loss_scale, int min_inliers) {
  sospnp::RansacOptions o;
  o.threshold = threshold;
  o.confidence = confidence;
  o.max_iterations = max_iterations;
  o.min_iterations = min_iterations;
  o.min_inliers = min_inliers;
  o.seed = seed;
  o.solve = solve;
  o.refine_lm = refine;
  o.refine = refine_options(loss, loss_scale, 100);
  return o;
}

}  // namespace sospnp_py
