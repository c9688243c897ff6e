// Robust pose: LO-RANSAC over P3P samples (sospnp/p3p.h), with the certified solver as local
// optimiser. What success means (min_inliers, the outcome): docs/ransac.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "sospnp/camera.h"
#include "sospnp/p3p.h"
#include "sospnp/refine.h"
#include "sospnp/types.h"

namespace sospnp {

struct RansacOptions {
  // Inlier threshold: reprojection error in pixels, or the angle in radians for the bearing
  // camera.
  double threshold = 4.0;
  double confidence = 0.9999;
  int max_iterations = 10000;
  int min_iterations = 0;
  uint64_t seed = 0;
  // Fewest inliers of a successful result; 0: the default rule for n correspondences, 6 (n >= 7),
  // 5 (n = 6), all n (n = 4, 5), 4 (n = 3) (docs/ransac.md). Otherwise >= 3.
  int min_inliers = 0;
  int lo_steps = 4;        // inner re-solves of one local optimisation
  SolveOptions solve;      // for the local optimisations and the final solve
  bool refine_lm = false;  // LM on reprojection error after the final solve
  RefineOptions refine;
};

// Why a RANSAC result is or is not a success.
enum class RansacOutcome {
  kSuccess,
  kTooFewInliers,      // no model, or the best has fewer than min_inliers inliers
  kDegenerateInliers,  // all the inliers' 3D points but at most one on a line: no support
};
const char* ransac_outcome_name(RansacOutcome o);  // "ok", "too_few_inliers", "degenerate_inliers"

struct RansacResult {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);
  std::vector<uint8_t> inliers;  // 1 = inlier at the returned pose (final solve's pose)
  int n_inliers = 0;
  int iterations = 0;  // RANSAC samples drawn
  int n_local_optimisations = 0;
  // true iff outcome is kSuccess: the returned pose has >= min_inliers inliers (at the returned
  // pose) and their 3D points are not all but at most one on a line. On failure R, t, q are
  // NaN, no inliers.
  bool success = false;
  RansacOutcome outcome = RansacOutcome::kTooFewInliers;
  int min_inliers = 0;            // the minimum that was applied (options.min_inliers or the default)
  int best_support = 0;           // inliers of the best model found (also on failure: a diagnostic)
  double score = 0.0;             // MSAC score of the returned pose
  double reprojection_rms = 0.0;  // RMS error over the inliers (px; rad for bearings)
  bool refined = false;
  PnPResult certificate;  // sospnp::solve_pnp on the final inlier set
};

// observations: 2 x n pixels through `camera`, or 3 x n bearings for the bearing camera.
RansacResult estimate_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                                  const RansacOptions& options = RansacOptions());

}  // namespace sospnp
