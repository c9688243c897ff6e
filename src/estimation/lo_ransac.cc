// LO-RANSAC for absolute pose, written once over a PoseEstimator (estimation/lo_ransac.h): seeded
// random minimal samples, the estimator's models scored by MSAC, every new best model locally
// optimised by the certified global solver on its inliers, adaptive stopping by confidence, a
// final certified solve on all inliers (optionally LM), then the success rule of
// docs/ransac.md: enough inliers at the returned pose, their 3D points not all but one on a
// line, nor a support the estimator calls degenerate (lines that leave the pose free).
#include "estimation/lo_ransac.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "parallel/interrupt.h"
#include "sospnp/errors.h"
#include "sospnp/refine.h"

namespace sospnp {

const char* ransac_outcome_name(RansacOutcome o) {
  switch (o) {
    case RansacOutcome::kSuccess: return "ok";
    case RansacOutcome::kTooFewInliers: return "too_few_inliers";
    case RansacOutcome::kDegenerateInliers: return "degenerate_inliers";
  }
  return "unknown";
}

namespace detail {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

int needed_iterations(int n_inliers, int n, double confidence, int max_iterations) {
  const double w = static_cast<double>(n_inliers) / std::max(n, 1);
  const double w3 = w * w * w;
  if (w3 >= 1.0) return 0;
  if (w3 <= 0.0) return max_iterations;
  const double k = std::log(1.0 - confidence) / std::log1p(-w3);
  if (!std::isfinite(k) || k >= max_iterations) return max_iterations;
  return static_cast<int>(std::ceil(k));
}

// True if all the 3D points of `idx` but at most one lie on one line (up to a relative 1e-5 of
// their spread). Points on a line leave the rotation about it free, whatever the camera; one
// point off it then fixes that rotation exactly whatever its observation, so it is no
// independent support: a sample with an outlier off the line explains every point of the line.
template <class Points>
bool degenerate(const Points& X, const std::vector<int>& idx) {
  const size_t k = idx.size();
  if (k < 4) return true;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int i : idx) mean += X(i);
  mean /= static_cast<double>(k);
  double spread = 0;
  for (int i : idx) spread = std::max(spread, (X(i) - mean).norm());
  if (!(spread > 0)) return true;
  const double tol = 1e-5 * spread;
  // A line through all but one point passes through two of any three distinct points: the
  // candidates are the lines through pairs of the first three distinct ones.
  Eigen::Vector3d a[3];
  int m = 0;
  for (size_t j = 0; j < k && m < 3; ++j) {
    bool fresh = true;
    for (int u = 0; u < m; ++u) fresh = fresh && (X(idx[j]) - a[u]).norm() > tol;
    if (fresh) a[m++] = X(idx[j]);
  }
  if (m < 3) return true;  // at most two distinct points
  for (int u = 0; u < 3; ++u) {
    const Eigen::Vector3d& p = a[u];
    const Eigen::Vector3d d = (a[(u + 1) % 3] - p).normalized();
    int off = 0;
    for (size_t j = 0; j < k && off <= 1; ++j) {
      const Eigen::Vector3d v = X(idx[j]) - p;
      off += (v - v.dot(d) * d).norm() > tol;
    }
    if (off <= 1) return true;
  }
  return false;
}

RansacResult failure(RansacResult res, RansacOutcome why) {
  res.success = false;
  res.outcome = why;
  res.R.setConstant(std::nan(""));
  res.t.setConstant(std::nan(""));
  res.q.setConstant(std::nan(""));
  std::fill(res.inliers.begin(), res.inliers.end(), 0);
  res.n_inliers = 0;
  res.score = kInf;
  res.reprojection_rms = std::nan("");
  res.refined = false;
  // No pose is returned, so no certificate vouches for one: status degenerate, no pose.
  res.certificate = PnPResult();
  res.certificate.status = Status::kDegenerate;
  res.certificate.certified = false;
  res.certificate.R = res.R;
  res.certificate.t = res.t;
  res.certificate.q = res.q;
  return res;
}

}  // namespace

void check_ransac_input(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d, Eigen::Index n_obs,
                        const RansacOptions& opt) {
  const Eigen::Index n = points3d.cols();
  if (n < 3) throw InvalidInput("points3d: need at least 3 points, got " + std::to_string(n));
  if (n_obs != n)
    throw InvalidInput("points2d: expected " + std::to_string(n) + " observations, got " +
                       std::to_string(n_obs));
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!(opt.threshold > 0) || !std::isfinite(opt.threshold))
    throw InvalidInput("threshold: must be positive and finite");
  if (!(opt.confidence > 0 && opt.confidence < 1)) throw InvalidInput("confidence: must be in (0, 1)");
  if (opt.max_iterations < 1) throw InvalidInput("max_iterations: must be >= 1");
  if (opt.min_iterations < 0) throw InvalidInput("min_iterations: must be >= 0");
  if (opt.min_inliers != 0 && opt.min_inliers < 3)
    throw InvalidInput("min_inliers: must be >= 3 (or 0 for the default)");
}

int effective_min_inliers(const RansacOptions& opt, int n) {
  if (opt.min_inliers > 0) return opt.min_inliers;
  // Three more than P3P's sample (which every model fits exactly, so it proves nothing); with 6
  // points one may be an outlier (5, OpenCV's rule); 4 or 5 points: all of them; at least one
  // beyond the sample (docs/ransac.md).
  if (n <= 5) return std::max(4, n);
  return std::min(6, n - 1);
}

namespace {

// The best model so far: its pose, MSAC score and inlier count.
struct BestModel {
  Pose pose;
  double score = kInf;
  int count = 0;
};

// The last solve of the local optimisation: its inlier set and its outcome. The solve is
// deterministic, so the same set solved again gives the same (the LO skips it). The LO solves
// without the in-front bound (lo_options): where they certify otherwise, that bound never ran,
// so the final solve's options give the same result and it takes this one (`final`).
struct LastSolve {
  std::vector<int> idx;
  bool ok = false;
  bool final = false;
  Pose pose;
  PnPResult result;
};

// The local optimisation wants a model to score, not a proof about it: no depth-constrained
// SDPs (the in-front bound, docs/in_front.md), which on a few inliers whose global minimum is
// behind the camera can take 100 ms; the final solve on all inliers keeps the caller's options.
SolveOptions lo_options(const SolveOptions& o) {
  SolveOptions lo = o;
  lo.max_depth_constraints = 0;
  return lo;
}

// The sampling loop: seeded minimal samples from `pool`, every model scored, every new best
// model locally optimised (the certified solver re-solved on its inliers while that lowers the
// MSAC score), adaptive stopping by confidence. Returns the number of iterations.
int sample_models(const PoseEstimator& est, const RansacOptions& opt, const std::vector<int>& pool,
                  double th2, BestModel& best, int& n_local_optimisations, LastSolve& solved) {
  constexpr int kS = PoseEstimator::kSampleSize;
  const int m = static_cast<int>(pool.size());
  std::vector<int> in;  // scratch: an inlier set
  const SolveOptions lo_opt = lo_options(opt.solve);
  auto count = [&](const Pose& p) {
    est.inliers(p, th2, in);
    return static_cast<int>(in.size());
  };
  std::mt19937_64 rng(opt.seed);
  auto draw = [&](int bound) {  // uniform in [0, bound) by rejection, platform independent
    const uint64_t lim = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % bound;
    uint64_t v;
    do { v = rng(); } while (v >= lim);
    return static_cast<int>(v % bound);
  };
  // A new best model whose inliers are the last set re-solved is not re-solved: that gives the
  // same pose, whose score was no better than the best then (and the best only improves).
  auto local_optimise = [&]() {
    ++n_local_optimisations;
    for (int step = 0; step < std::max(opt.lo_steps, 1); ++step) {
      Pose p;
      est.inliers(best.pose, th2, in);
      if (in == solved.idx) break;
      solved.idx.assign(in.begin(), in.end());
      solved.ok = est.solve(in, lo_opt, p, &solved.result);
      const PnPResult& r = solved.result;
      solved.final = solved.ok && (opt.solve.max_depth_constraints == 0 ||
                                   (r.certified && r.certificate != Certificate::kInFront));
      if (!solved.ok) break;
      solved.pose = p;
      const double s = est.score(p, th2, kInf);
      if (!(s < best.score)) break;
      const int cnt = count(p);
      const bool same = cnt == best.count;
      best = {p, s, cnt};
      if (same) break;
    }
  };

  int needed = opt.max_iterations;
  int it = 0;
  std::vector<Pose> models;
  if (m < kS) return 0;
  for (; it < opt.max_iterations && (it < needed || it < opt.min_iterations); ++it) {
    // Cancellation point (Ctrl-C): once per sample, between units of work.
    detail::interruption_point();
    int s[kS];
    s[0] = draw(m);
    do { s[1] = draw(m); } while (s[1] == s[0]);
    do { s[2] = draw(m); } while (s[2] == s[0] || s[2] == s[1]);
    for (int& k : s) k = pool[k];
    est.generate(s, models);
    bool improved = false;
    for (const Pose& p : models) {
      const double score = est.score(p, th2, best.score);
      if (score < best.score) {
        best = {p, score, count(p)};
        improved = true;
      }
    }
    if (improved) {
      if (best.count >= kS + 1) local_optimise();
      needed = needed_iterations(best.count, m, opt.confidence, opt.max_iterations);
    }
  }
  return it;
}

// Final certified solve on all inliers `in` of `best`, repeated while the inlier set changes.
// A later round that loses inliers is not taken; the first is taken unless its pose explains
// fewer than half of the model's inliers (or fewer than min_inliers): e.g. a minimum with the
// points behind the camera (the relaxation can return Eq. (1)'s mirror minimum), whose points
// are never inliers. Updates best and in; returns the certificate of the pose kept.
PnPResult final_solve(const PoseEstimator& est, const RansacOptions& opt, double th2, int min_inliers,
                      const LastSolve& solved, Pose& best, std::vector<int>& in) {
  est.inliers(best, th2, in);
  std::vector<int> in_new;
  PnPResult cert;
  bool have = false, rejected = false;
  for (int round = 0; round < 5; ++round) {
    Pose p;
    PnPResult r;
    if (round == 0 && solved.final && in == solved.idx) {  // the LO's last solve: the same result
      p = solved.pose;
      r = solved.result;
    } else if (!est.solve(in, opt.solve, p, &r)) {
      break;
    }
    est.inliers(p, th2, in_new);
    const size_t keep = have ? in.size() : std::max<size_t>(min_inliers, (in.size() + 1) / 2);
    if (in_new.size() < keep) {
      if (!have) {
        cert = std::move(r);
        rejected = true;
      }
      break;
    }
    best = p;
    cert = std::move(r);
    have = true;
    if (in_new == in) break;
    in.swap(in_new);
  }
  if (have) return cert;
  // No solve on the inlier set was kept: keep the model, uncertified.
  if (rejected) {
    // The solver's pose (in cert) was not returned: its status must not vouch for the pose.
    const bool mirror = 2 * cert.n_positive_depth <= cert.n_points;
    cert.status = mirror ? Status::kBehindCamera : Status::kNotCertified;
    cert.certified = false;
    cert.certificate = Certificate::kNone;
  } else {
    cert = PnPResult();
    cert.status = Status::kNotCertified;
  }
  cert.R = best.R;
  cert.t = best.t;
  cert.q = rotation_to_quat(best.R);
  return cert;
}

}  // namespace

RansacResult lo_ransac(const PoseEstimator& est, const RansacOptions& opt) {
  const int n = est.num_data();
  const double th2 = opt.threshold * opt.threshold;
  RansacResult res;
  res.inliers.assign(n, 0);
  res.min_inliers = effective_min_inliers(opt, n);
  std::vector<int> pool;
  for (int i = 0; i < n; ++i)
    if (est.usable(i)) pool.push_back(i);

  BestModel best;
  LastSolve solved;
  res.iterations = sample_models(est, opt, pool, th2, best, res.n_local_optimisations, solved);
  res.best_support = std::isfinite(best.score) ? best.count : 0;
  if (!std::isfinite(best.score) || best.count < res.min_inliers)
    return failure(std::move(res), RansacOutcome::kTooFewInliers);

  std::vector<int> in, in_new;
  res.certificate = final_solve(est, opt, th2, res.min_inliers, solved, best.pose, in);

  // LM on the inliers, kept only if its pose still has min_inliers inliers.
  Pose out = best.pose;
  if (opt.refine_lm) {
    Pose p = best.pose;
    if (est.refine(in, opt.refine, p)) {
      est.inliers(p, th2, in_new);
      if (static_cast<int>(in_new.size()) >= res.min_inliers) {
        out = p;
        res.refined = true;
      }
    }
  }
  // The result's inliers are those of the returned pose; the success rule is checked on them.
  est.inliers(out, th2, in);
  res.R = out.R;
  res.t = out.t;
  res.q = rotation_to_quat(out.R);
  if (static_cast<int>(in.size()) < res.min_inliers)
    return failure(std::move(res), RansacOutcome::kTooFewInliers);
  if (degenerate([&](int i) { return est.point(i); }, in) || est.degenerate_support(in))
    return failure(std::move(res), RansacOutcome::kDegenerateInliers);
  for (int i : in) res.inliers[i] = 1;
  res.n_inliers = static_cast<int>(in.size());
  res.score = est.score(out, th2, kInf);
  res.reprojection_rms = est.rms(in, out);
  res.success = true;
  res.outcome = RansacOutcome::kSuccess;
  return res;
}

}  // namespace detail

}  // namespace sospnp
