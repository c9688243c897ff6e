// LO-RANSAC for the pose of a camera rig (generalized absolute pose): gP3P hypotheses from seeded
// random minimal samples of rays, MSAC scoring by the reprojection error of each observation in
// its own camera (pixels; the angle for bearing cameras), local optimisation of every new best
// hypothesis by the certified generalized solver on its inlier set, adaptive stopping by
// confidence, and a final certified solve on all inliers. A point behind its camera (against
// the observed ray) is never an inlier, and a hypothesis with a sampled point behind is dropped.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "sospnp/generalized.h"
#include "sospnp/gp3p.h"
#include "sospnp/rig.h"

namespace sospnp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct RigScorer {
  const Eigen::Ref<const Eigen::Matrix3Xd>& X;
  const Eigen::Ref<const Eigen::MatrixXd>& obs;
  const Eigen::Ref<const Eigen::VectorXi>& cam;
  const Rig& rig;
  const Eigen::Matrix3Xd& Ucam;  // observed bearings, camera frames
  const std::vector<uint8_t>& usable;
  double th2;

  double err2(Eigen::Index i, const Pose& p) const {
    if (!usable[i]) return kInf;
    const int k = cam[i];
    const Pose& ck = rig.cam_from_rig[k];
    const Eigen::Vector3d P = ck.R * (p.R * X.col(i) + p.t) + ck.t;
    const double along = P.dot(Ucam.col(i));
    if (!(along > 0)) return kInf;  // behind the camera, against the observed ray
    const Camera& c = rig.cameras[k];
    if (c.is_bearing()) {
      const double ang = std::atan2(P.cross(Ucam.col(i)).norm(), along);
      return ang * ang;
    }
    const Eigen::Vector2d e = c.project(P) - obs.col(i);
    const double s = e.squaredNorm();
    return std::isfinite(s) ? s : kInf;
  }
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

bool solve_subset(const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Matrix3Xd& U,
                  const Eigen::Matrix3Xd& C, const std::vector<int>& idx, const SolveOptions& opt, Pose& pose,
                  PnPResult* out) {
  if (idx.size() < 3) return false;
  Eigen::Matrix3Xd Xs(3, idx.size()), Us(3, idx.size()), Cs(3, idx.size());
  for (size_t k = 0; k < idx.size(); ++k) {
    Xs.col(k) = X.col(idx[k]);
    Us.col(k) = U.col(idx[k]);
    Cs.col(k) = C.col(idx[k]);
  }
  PnPResult r = solve_generalized_pnp(Xs, Us, Cs, Eigen::VectorXd(), opt);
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

RansacResult estimate_generalized_pose_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                              const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                              const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                              const Rig& rig, const RansacOptions& opt) {
  rig.validate();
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

  Eigen::Matrix3Xd C, U;
  rig.rays(observations, camera_index, C, U);
  Eigen::Matrix3Xd Ucam(3, n);
  for (Eigen::Index i = 0; i < n; ++i) Ucam.col(i) = rig.cam_from_rig[camera_index[i]].R * U.col(i);
  std::vector<uint8_t> usable(n);
  std::vector<int> pool;
  for (Eigen::Index i = 0; i < n; ++i) {
    usable[i] = U.col(i).allFinite() ? 1 : 0;
    if (usable[i]) pool.push_back(static_cast<int>(i));
  }
  const RigScorer sc{points3d, observations, camera_index, rig, Ucam, usable, opt.threshold * opt.threshold};
  RansacResult res;
  res.inliers.assign(n, 0);
  const int m = static_cast<int>(pool.size());

  Pose best;
  double best_score = kInf;
  int best_count = 0;
  std::mt19937_64 rng(opt.seed);
  auto draw = [&](int bound) {
    const uint64_t lim = std::numeric_limits<uint64_t>::max() - std::numeric_limits<uint64_t>::max() % bound;
    uint64_t v;
    do { v = rng(); } while (v >= lim);
    return static_cast<int>(v % bound);
  };

  auto local_optimise = [&]() {
    ++res.n_local_optimisations;
    for (int step = 0; step < std::max(opt.lo_steps, 1); ++step) {
      Pose p;
      if (!solve_subset(points3d, U, C, sc.inliers(best), opt.solve, p, nullptr)) break;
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
      Eigen::Matrix3d Xs, Us, Cs;
      for (int k = 0; k < 3; ++k) {
        Xs.col(k) = points3d.col(pool[s[k]]);
        Us.col(k) = U.col(pool[s[k]]);
        Cs.col(k) = C.col(pool[s[k]]);
      }
      bool improved = false;
      for (const Pose& p : gp3p(Xs, Us, Cs)) {
        bool front = true;  // gP3P's depths are positive along the rig rays; check each camera
        for (int k = 0; k < 3; ++k) front = front && std::isfinite(sc.err2(pool[s[k]], p));
        if (!front) continue;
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
  bool have = false;
  for (int round = 0; round < 5; ++round) {
    Pose p;
    PnPResult r;
    if (!solve_subset(points3d, U, C, in, opt.solve, p, &r)) break;
    const std::vector<int> in_new = sc.inliers(p);
    // Later rounds keep the larger set; the first accepts the certified pose unless it explains
    // fewer than half of the hypothesis' inliers (e.g. a minimum behind the cameras).
    if (in_new.size() < std::max<size_t>(3, have ? in.size() : (in.size() + 1) / 2)) break;
    best = p;
    cert = std::move(r);
    have = true;
    if (in_new == in) break;
    in = in_new;
  }
  if (!have) {  // the solver failed or its pose lost inliers: keep the hypothesis, uncertified
    cert = PnPResult();
    cert.status = Status::kNotCertified;
    cert.R = best.R;
    cert.t = best.t;
    cert.q = rotation_to_quat(best.R);
  }
  res.R = best.R;
  res.t = best.t;
  res.certificate = std::move(cert);
  for (int i : in) res.inliers[i] = 1;
  res.n_inliers = static_cast<int>(in.size());

  Eigen::Matrix3Xd Xi(3, in.size());
  Eigen::MatrixXd Oi(observations.rows(), in.size());
  Eigen::VectorXi Ki(in.size());
  for (size_t k = 0; k < in.size(); ++k) {
    Xi.col(k) = points3d.col(in[k]);
    Oi.col(k) = observations.col(in[k]);
    Ki[k] = camera_index[in[k]];
  }
  if (opt.refine_lm) {
    const RefineResult rr = refine_generalized_pose_lm(Xi, Oi, Ki, rig, res.R, res.t, opt.refine);
    if (rr.R.allFinite() && rr.t.allFinite()) {
      res.R = rr.R;
      res.t = rr.t;
      res.refined = true;
    }
  }
  res.q = rotation_to_quat(res.R);
  res.score = sc.score(Pose{res.R, res.t});
  double s = 0;
  for (int i : in) s += std::min(sc.err2(i, Pose{res.R, res.t}), 1e300);
  res.reprojection_rms = std::sqrt(s / std::max<size_t>(in.size(), 1));
  res.success = true;
  return res;
}

}  // namespace sospnp
