// One LO-RANSAC over an estimator (in the manner of PoseLib's robust/ransac_impl.h): the loop
// (seeded minimal samples, MSAC scoring, local optimisation of every new best model, adaptive
// stopping, the final re-solve and refinement, the success rule) is written once here; what
// depends on the geometry is a PoseEstimator: its minimal solver, its residual, its certified
// re-solve on a subset and its LM. The central camera (P3P) and the rig (gP3P) are the two
// estimators of estimation/estimators.h; the public front doors are sospnp/ransac.h and
// sospnp/rig.h. docs/ransac.md states the rule for success.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "sospnp/ransac.h"
#include "sospnp/types.h"

namespace sospnp::detail {

// The geometry a RANSAC runs on: n data (correspondences), of which some are usable (their
// observation could be turned into a ray), models are poses.
class PoseEstimator {
 public:
  static constexpr int kSampleSize = 3;  // P3P and gP3P

  virtual ~PoseEstimator() = default;
  virtual int num_data() const = 0;
  virtual bool usable(int i) const = 0;
  virtual Eigen::Vector3d point(int i) const = 0;  // datum i's 3D point (world frame)
  // Every model of the minimal solver on the sample (kSampleSize data indices), appended to
  // `models` (cleared first); models the data of the sample contradict (a sampled point behind
  // its camera) are left out.
  virtual void generate(const int* sample, std::vector<Pose>& models) const = 0;
  // Squared residual of datum i at the pose (pixels^2, rad^2 for bearings); infinity where it
  // cannot be projected or lies behind its camera (against the observed ray): such a datum is
  // never an inlier.
  virtual double err2(int i, const Pose& pose) const = 0;
  // MSAC score sum_i min(err2_i, th2); infinity as soon as the sum exceeds `bound`.
  virtual double score(const Pose& pose, double th2, double bound) const = 0;
  // The data with err2 <= th2, in increasing order.
  virtual void inliers(const Pose& pose, double th2, std::vector<int>& out) const = 0;
  // The certified global solver on a subset (>= 3 data); false if it gives no finite pose.
  virtual bool solve(const std::vector<int>& idx, const SolveOptions& options, Pose& pose,
                     PnPResult* result) const = 0;
  // LM on the reprojection error of a subset from `pose` (through the public LM, refine.h or
  // rig.h); false (pose unchanged) if it gives no finite pose.
  virtual bool refine(const std::vector<int>& idx, const RefineOptions& options, Pose& pose) const = 0;
  // RMS error over the subset as the public API reports it (pixels; radians for bearings).
  virtual double rms(const std::vector<int>& idx, const Pose& pose) const = 0;
  // True if the inliers leave the pose free whatever their observations but for what at most
  // one datum fixes (the success rule's hook beyond collinear points; lines: pnpl_ransac.cc).
  virtual bool degenerate_support(const std::vector<int>& inliers) const {
    (void)inliers;
    return false;
  }
};

// score() and inliers() written once over the estimator's residual, so that the hot loop (every
// point, every model) makes no virtual call: Derived has `residual()`, a small copyable functor
// `double operator()(int i, const Pose&) const` (estimation/estimators.h).
template <class Derived>
class MsacEstimator : public PoseEstimator {
 public:
  double err2(int i, const Pose& p) const final { return self().residual()(i, p); }
  double score(const Pose& pose, double th2, double bound) const override {
    const auto r = self().residual();  // locals: kept in registers across the camera calls
    const Pose p = pose;
    const int n = num_data();
    double s = 0;
    for (int i = 0; i < n; ++i) {
      const double e = r(i, p);
      s += e < th2 ? e : th2;
      if (s > bound) return std::numeric_limits<double>::infinity();
    }
    return s;
  }
  void inliers(const Pose& pose, double th2, std::vector<int>& out) const override {
    const auto r = self().residual();
    const Pose p = pose;
    const int n = num_data();
    out.clear();
    for (int i = 0; i < n; ++i)
      if (r(i, p) <= th2) out.push_back(i);
  }

 private:
  const Derived& self() const { return static_cast<const Derived&>(*this); }
};

// The front doors' common checks: at least 3 finite points, one observation each, the options'
// values (threshold, confidence, iteration counts, min_inliers); throws InvalidInput naming the
// argument.
void check_ransac_input(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d, Eigen::Index n_observations,
                        const RansacOptions& options);

// The effective minimum inlier count for n data: options.min_inliers, or the default rule
// (docs/ransac.md) when it is 0.
int effective_min_inliers(const RansacOptions& options, int n);

// LO-RANSAC over the estimator (options already checked).
RansacResult lo_ransac(const PoseEstimator& estimator, const RansacOptions& options);

}  // namespace sospnp::detail
