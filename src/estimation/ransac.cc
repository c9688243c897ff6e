// LO-RANSAC for absolute pose: P3P hypotheses from seeded random minimal samples, MSAC scoring by
// reprojection error (pixels through the camera; angle for bearings), local optimisation of
// every new best hypothesis by the certified global solver on its inlier set, adaptive stopping
// by confidence, and a final certified solve on all inliers.
#include "sospnp/ransac.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "sospnp/solve_pnp.h"

namespace sospnp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Scorer {
  const Eigen::Ref<const Eigen::Matrix3Xd>& X;
  const Eigen::Ref<const Eigen::MatrixXd>& obs;
  const Eigen::Matrix3Xd& U;
  const std::vector<uint8_t>& usable;
  const Camera& cam;
  double th2;

  // Squared error of point i (pixels^2, or rad^2 for bearings); inf if it cannot be projected
  // or lies behind the camera (its depth along the observed ray is <= 0: a pinhole projects a
  // mirrored scene onto the same pixels, so without this a pose with every point behind could
  // score as well as the true one).
  double err2(Eigen::Index i, const Pose& p) const {
    if (!usable[i]) return kInf;
    const Eigen::Vector3d P = p.R * X.col(i) + p.t;
    if (!(P.dot(U.col(i)) > 0)) return kInf;
    if (cam.is_bearing()) {
      const double ang = std::atan2(P.cross(U.col(i)).norm(), P.dot(U.col(i)));
      return ang * ang;
    }
    const Eigen::Vector2d e = cam.project(P) - obs.col(i);
    const double s = e.squaredNorm();
    return std::isfinite(s) ? s : kInf;
  }
  // MSAC score, stopping early once above `bound`.
  double score(const Pose& p, double bound = kInf) const {
    double s = 0;
    for (Eigen::Index i = 0; i < X.cols(); ++i) {
      s += std::min(err2(i, p), th2);
      if (s > bound) return kInf;
    }
    return s;
  }
  std::vector<int> inliers(const Pose& p) const {
    std::vector<int> in;
    for (Eigen::Index i = 0; i < X.cols(); ++i)
      if (err2(i, p) <= th2) in.push_back(static_cast<int>(i));
    return in;
  }
};

// The certified solver on a subset; false if it has no finite pose.
bool solve_subset(const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Matrix3Xd& U,
                  const std::vector<int>& idx, const SolveOptions& opt, Pose& pose, PnPResult* out) {
  if (idx.size() < 3) return false;
  Eigen::Matrix3Xd Xs(3, idx.size()), Us(3, idx.size());
  for (size_t k = 0; k < idx.size(); ++k) {
    Xs.col(k) = X.col(idx[k]);
    Us.col(k) = U.col(idx[k]);
  }
  PnPResult r = solve_pnp(Xs, Us, Eigen::VectorXd(), opt);
  if (!r.R.allFinite() || !r.t.allFinite()) return false;
  pose.R = r.R;
  pose.t = r.t;
  if (out) *out = std::move(r);
  return true;
}

int needed_iterations(int n_inliers, int n, double confidence, int max_iterations) {
  const double w = static_cast<double>(n_inliers) / std::max(n, 1);
  const double w3 = w * w * w;
  if (w3 >= 1.0) return 0;
  if (w3 <= 0.0) return max_iterations;
  const double k = std::log(1.0 - confidence) / std::log1p(-w3);
  if (!std::isfinite(k) || k >= max_iterations) return max_iterations;
  return static_cast<int>(std::ceil(k));
}

}  // namespace

RansacResult estimate_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                                  const RansacOptions& opt) {
  camera.validate();
  const Eigen::Index n = points3d.cols();
  if (n < 3) throw InvalidInput("points3d: need at least 3 points, got " + std::to_string(n));
  if (observations.cols() != n)
    throw InvalidInput("points2d: expected " + std::to_string(n) + " observations, got " +
                       std::to_string(observations.cols()));
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!(opt.threshold > 0) || !std::isfinite(opt.threshold))
    throw InvalidInput("threshold: must be positive and finite");
  if (!(opt.confidence > 0 && opt.confidence < 1)) throw InvalidInput("confidence: must be in (0, 1)");
  if (opt.max_iterations < 1) throw InvalidInput("max_iterations: must be >= 1");

  const Eigen::Matrix3Xd U = camera.to_bearings(observations);
  std::vector<uint8_t> usable(n);
  std::vector<int> pool;
  for (Eigen::Index i = 0; i < n; ++i) {
    usable[i] = U.col(i).allFinite() ? 1 : 0;
    if (usable[i]) pool.push_back(static_cast<int>(i));
  }
  const Scorer sc{points3d, observations, U, usable, camera, opt.threshold * opt.threshold};
  RansacResult res;
  res.inliers.assign(n, 0);
  const int m = static_cast<int>(pool.size());

  Pose best;
  double best_score = kInf;
  int best_count = 0;
  std::mt19937_64 rng(opt.seed);
  auto draw = [&](int bound) {  // uniform in [0, bound) by rejection, platform independent
    const uint64_t lim = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % bound;
    uint64_t v;
    do { v = rng(); } while (v >= lim);
    return static_cast<int>(v % bound);
  };

  auto local_optimise = [&]() {
    ++res.n_local_optimisations;
    for (int step = 0; step < std::max(opt.lo_steps, 1); ++step) {
      Pose p;
      if (!solve_subset(points3d, U, sc.inliers(best), opt.solve, p, nullptr)) break;
      const double s = sc.score(p);
      if (!(s < best_score)) break;
      const int cnt = static_cast<int>(sc.inliers(p).size());
      const bool same = cnt == best_count;
      best = p;
      best_score = s;
      best_count = cnt;
      if (same) break;
    }
  };

  int needed = opt.max_iterations;
  int it = 0;
  if (m >= 3) {
    for (; it < opt.max_iterations && (it < needed || it < opt.min_iterations); ++it) {
      int s[3];
      s[0] = draw(m);
      do { s[1] = draw(m); } while (s[1] == s[0]);
      do { s[2] = draw(m); } while (s[2] == s[0] || s[2] == s[1]);
      Eigen::Matrix3d Xs, Us;
      for (int k = 0; k < 3; ++k) {
        Xs.col(k) = points3d.col(pool[s[k]]);
        Us.col(k) = U.col(pool[s[k]]);
      }
      bool improved = false;
      for (const Pose& p : p3p(Xs, Us)) {
        const double score = sc.score(p, best_score);
        if (score < best_score) {
          best = p;
          best_score = score;
          best_count = static_cast<int>(sc.inliers(p).size());
          improved = true;
        }
      }
      if (improved) {
        if (best_count >= 4) local_optimise();
        needed = needed_iterations(best_count, m, opt.confidence, opt.max_iterations);
      }
    }
  }
  res.iterations = it;
  if (!std::isfinite(best_score) || best_count < 3) {
    res.R.setConstant(std::nan(""));
    res.t.setConstant(std::nan(""));
    res.q.setConstant(std::nan(""));
    res.certificate.status = Status::kDegenerate;
    res.certificate.certified = false;
    return res;
  }

  // Final certified solve on all inliers, repeated while the inlier set changes.
  std::vector<int> in = sc.inliers(best);
  PnPResult cert;
  bool have = false, rejected = false;
  for (int round = 0; round < 5; ++round) {
    Pose p;
    PnPResult r;
    if (!solve_subset(points3d, U, in, opt.solve, p, &r)) break;
    const std::vector<int> in_new = sc.inliers(p);
    // A solve that loses inliers is not taken (the previous, larger set stays), even in the
    // first round: e.g. a pose with the points behind the camera (method relaxation can
    // return Eq. (1)'s mirror minimum), whose points are never inliers.
    if (in_new.size() < in.size()) {
      if (!have) {
        cert = std::move(r);
        rejected = true;
      }
      break;
    }
    best = p;
    cert = std::move(r);
    have = true;
    if (in_new == in || in_new.size() < 3) break;
    in = in_new;
  }
  if (!have) {  // no solve on the inlier set was kept: keep the hypothesis, uncertified
    if (rejected) {
      // The solver's pose (in cert) was not returned: its status must not vouch for the pose.
      const bool mirror = 2 * cert.n_positive_depth <= cert.n_points;
      cert.status = mirror ? Status::kBehindCamera : Status::kNotCertified;
      cert.certified = false;
      cert.certificate = Certificate::kNone;
    } else {
      cert.status = Status::kDegenerate;
    }
    cert.R = best.R;
    cert.t = best.t;
  }
  res.R = best.R;
  res.t = best.t;
  res.certificate = std::move(cert);
  for (int i : in) res.inliers[i] = 1;
  res.n_inliers = static_cast<int>(in.size());

  Eigen::Matrix3Xd Xi(3, in.size());
  Eigen::MatrixXd Oi(observations.rows(), in.size());
  for (size_t k = 0; k < in.size(); ++k) {
    Xi.col(k) = points3d.col(in[k]);
    Oi.col(k) = observations.col(in[k]);
  }
  if (opt.refine_lm) {
    const RefineResult rr = refine_pose_lm(Xi, Oi, camera, res.R, res.t, opt.refine);
    if (rr.R.allFinite() && rr.t.allFinite()) {
      res.R = rr.R;
      res.t = rr.t;
      res.refined = true;
    }
  }
  res.q = rotation_to_quat(res.R);
  res.score = sc.score(Pose{res.R, res.t});
  res.reprojection_rms = camera.is_bearing() ? [&] {
    double s = 0;
    for (int i : in) s += sc.err2(i, Pose{res.R, res.t});
    return std::sqrt(s / std::max<size_t>(in.size(), 1));
  }()
                                             : reprojection_rms(Xi, Oi, camera, res.R, res.t);
  res.success = true;
  return res;
}

}  // namespace sospnp
