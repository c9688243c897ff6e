// LO-RANSAC over points and lines, estimate_pnpl_ransac (sospnp/pnpl.h, docs/lines.md): the one
// LO-RANSAC loop (estimation/lo_ransac.h) over a points-and-lines estimator. Data: the n points,
// then the m lines. Minimal samples: any three items, solved by the solver of their mix (P3P,
// P2P1L, P1P2L, P3L: sospnp/p3p.h, sospnp/minimal_pnpl.h); MSAC on both residuals in pixels
// (a point's reprojection error; a line: the mean of the squared distances of its two projected
// 3D points to the observed image line); the re-solves by solve_pnpl on the inliers; LM by
// refine_pnpl_lm. A datum behind the camera (a point against its observed ray, a line with a
// 3D point at z <= 0 or outside the camera's image) is never an inlier. Success also needs
// inliers that fix the pose: not lines all parallel or all through one point with at most one
// point (degenerate_inliers).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "estimation/estimators.h"
#include "estimation/line_refine.h"
#include "estimation/lo_ransac.h"
#include "geometry/line_cost.h"
#include "simd/dispatch.h"
#include "sospnp/minimal_pnpl.h"
#include "sospnp/p3p.h"
#include "sospnp/pnpl.h"

namespace sospnp {

namespace detail {

namespace {

using Cols = Eigen::Ref<const Eigen::Matrix3Xd>;
using Obs = Eigen::Ref<const Eigen::MatrixXd>;

// Squared residual of datum i: a point (CentralResidual), or line i - n.
struct PointLineResidual {
  CentralResidual point;
  int n;
  const double* L;  // 3D line points, 3 x 2m (contiguous)
  const double* l;  // observed image lines, 3 x m
  const uint8_t* usable;

  // always inlined: GCC kept it out of line (a call per datum, the pose reloaded each time)
  SOSPNP_ALWAYS_INLINE double operator()(int i, const Pose& p) const {
    if (i < n) return point(i, p);
    if (!usable[i]) return kNoResidual;
    const int j = i - n;
    const Eigen::Map<const Eigen::Vector3d> lj(l + 3 * j);
    double s = 0;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d P = p.R * Eigen::Map<const Eigen::Vector3d>(L + 6 * j + 3 * k) + p.t;
      double d;
      if (point.bearing) {
        const double nrm = P.norm();
        if (!(nrm > 0)) return kNoResidual;
        d = lj.dot(P) / nrm;
      } else {
        if (!(P[2] > 0)) return kNoResidual;
        const Eigen::Vector2d px = point.pinhole.on ? point.pinhole(P) : point.camera->project(P);
        d = lj.head<2>().dot(px) + lj[2];
      }
      s += d * d;
    }
    return std::isfinite(s) ? 0.5 * s : kNoResidual;
  }
};

// The MSAC loops' residuals for the pinhole camera over blocks of data (structure of arrays,
// the branches as masks, so that the compiler vectorises a block): PointLineResidual's values,
// the same operations per datum; the points by PinholePoints (estimation/estimators.h).
class PinholeBlocks {
 public:
  static constexpr int kBlock = PinholePoints::kBlock;

  PinholeBlocks(const Cols& X, const Eigen::Matrix3Xd& U, const Obs& obs, const Eigen::Matrix3Xd& L,
                const Eigen::Matrix3Xd& l, const std::vector<uint8_t>& usable, const PinholeProjection& k)
      : points_(X, U, obs, usable.data(), k),
        n_(static_cast<int>(X.cols())),
        m_(static_cast<int>(l.cols())),
        k_(k) {
    for (auto* v : {&A0_, &A1_, &A2_, &B0_, &B1_, &B2_, &l0_, &l1_, &l2_, &lok_}) v->resize(m_);
    for (int j = 0; j < m_; ++j) {
      A0_[j] = L(0, 2 * j), A1_[j] = L(1, 2 * j), A2_[j] = L(2, 2 * j);
      B0_[j] = L(0, 2 * j + 1), B1_[j] = L(1, 2 * j + 1), B2_[j] = L(2, 2 * j + 1);
      l0_[j] = l(0, j), l1_[j] = l(1, j), l2_[j] = l(2, j);
      lok_[j] = usable[n_ + j] ? 1.0 : 0.0;
    }
  }

  // Calls f(i0, cnt, e) for the blocks of data in order (points, then lines), e[k] the squared
  // residual of datum i0 + k; stops when f returns false.
  template <class F>
  void for_blocks(const Pose& p, F&& f) const {
    alignas(64) double e[kBlock];
    for (int i0 = 0; i0 < n_; i0 += kBlock) {
      const int cnt = std::min(kBlock, n_ - i0);
      points_.residuals(p, i0, cnt, e);
      if (!f(i0, cnt, e)) return;
    }
    for (int j0 = 0; j0 < m_; j0 += kBlock) {
      const int cnt = std::min(kBlock, m_ - j0);
      lines(p, j0, cnt, e);
      if (!f(n_ + j0, cnt, e)) return;
    }
  }

 private:
  // PointLineResidual's pinhole line value: both ends in front, half the sum of the squared
  // distances of their pixels to the image line.
  void lines(const Pose& p, int j0, int cnt, double* __restrict e) const {
    const ScalarPose s(p);
    const PinholeProjection k = k_;
    const double *A0 = A0_.data() + j0, *A1 = A1_.data() + j0, *A2 = A2_.data() + j0;
    const double *B0 = B0_.data() + j0, *B1 = B1_.data() + j0, *B2 = B2_.data() + j0;
    const double *l0 = l0_.data() + j0, *l1 = l1_.data() + j0, *l2 = l2_.data() + j0, *ok = lok_.data() + j0;
    for (int c = 0; c < cnt; ++c) {
      double a0, a1, a2, b0, b1, b2;
      s.apply(A0[c], A1[c], A2[c], a0, a1, a2);
      s.apply(B0[c], B1[c], B2[c], b0, b1, b2);
      const double xa = a0 / a2, ya = a1 / a2, xb = b0 / b2, yb = b1 / b2;
      const double da = l0[c] * k.u(xa, ya) + l1[c] * k.v(ya) + l2[c];
      const double db = l0[c] * k.u(xb, yb) + l1[c] * k.v(yb) + l2[c];
      const double sq = da * da + db * db;
      const double half = 0.5 * sq;
      const bool in = (ok[c] != 0) & (a2 > 0) & (b2 > 0) & (half - half == 0);
      e[c] = in ? half : kNoResidual;
    }
  }

  PinholePoints points_;
  int n_, m_;
  PinholeProjection k_;
  std::vector<double> A0_, A1_, A2_, B0_, B1_, B2_, l0_, l1_, l2_, lok_;
};

template <class M>
Eigen::MatrixXd gather(const M& A, const std::vector<int>& idx, int width) {
  Eigen::MatrixXd out(A.rows(), width * static_cast<Eigen::Index>(idx.size()));
  for (size_t k = 0; k < idx.size(); ++k)
    out.middleCols(width * k, width) = A.middleCols(width * idx[k], width);
  return out;
}

class PointLineEstimator final : public BlockMsacEstimator<PointLineEstimator, PinholeBlocks> {
 public:
  PointLineEstimator(const Cols& X, const Obs& obs, const Cols& L, const Obs& lobs, const Camera& camera)
      : X_(X), obs_(obs), L_(L), lobs_(lobs), camera_(camera), n_(static_cast<int>(X.cols())) {
    const Eigen::Index m = L.cols() / 2;
    U_ = camera.to_bearings(obs);
    const Eigen::Matrix3Xd E = camera.to_bearings(lobs);  // the segments' end bearings
    N_.resize(3, m);
    l_.resize(3, m);
    usable_.resize(n_ + m);
    for (int i = 0; i < n_; ++i) usable_[i] = U_.col(i).allFinite() ? 1 : 0;
    for (Eigen::Index j = 0; j < m; ++j) {
      Eigen::Vector3d nj, lj;
      const bool ok = lm::image_line(E.col(2 * j), E.col(2 * j + 1), true, nj) &&
                      lm::image_line(lobs.col(2 * j), lobs.col(2 * j + 1), camera.is_bearing(), lj);
      usable_[n_ + j] = ok ? 1 : 0;
      N_.col(j) = ok ? nj : Eigen::Vector3d::Constant(std::nan(""));
      l_.col(j) = ok ? lj : Eigen::Vector3d::Constant(std::nan(""));
    }
    Lc_ = L;
    const PinholeProjection k = PinholeProjection::of(camera);
    if (k.on) blocks_.emplace(X_, U_, obs, Lc_, l_, usable_, k);
  }

  int num_data() const override { return static_cast<int>(usable_.size()); }
  bool usable(int i) const override { return usable_[i] != 0; }
  // a line's midpoint stands for it in the success rule's collinearity test
  Eigen::Vector3d point(int i) const override {
    return i < n_ ? Eigen::Vector3d(X_.col(i))
                  : Eigen::Vector3d(0.5 * (L_.col(2 * (i - n_)) + L_.col(2 * (i - n_) + 1)));
  }
  // Inlier lines that leave the pose free (all parallel, or all through one point) with at
  // most one inlier point, which then fixes the free motion from its own observation alone: no
  // independent support, as one point off a line of points (lo_ransac.cc).
  bool degenerate_support(const std::vector<int>& idx) const override {
    std::vector<int> p, l;
    split(idx, p, l);
    return p.size() <= 1 && !l.empty() && lines_leave_pose_free(gather(Lc_, l, 2), Eigen::VectorXd());
  }
  void generate(const int* sample, std::vector<Pose>& models) const override;
  bool solve(const std::vector<int>& idx, const SolveOptions& options, Pose& pose,
             PnPResult* result) const override;
  bool refine(const std::vector<int>& idx, const RefineOptions& options, Pose& pose) const override;
  double rms(const std::vector<int>& idx, const Pose& pose) const override {
    double s = 0;
    for (int i : idx) s += std::min(err2(i, pose), 1e300);
    return std::sqrt(s / std::max<size_t>(idx.size(), 1));
  }

  PointLineResidual residual() const {
    return {CentralResidual::of(X_, obs_, U_, usable_, camera_), n_, Lc_.data(), l_.data(), usable_.data()};
  }

 private:
  // idx split into points and lines (line indices from 0).
  void split(const std::vector<int>& idx, std::vector<int>& p, std::vector<int>& l) const {
    for (int i : idx) (i < n_ ? p : l).push_back(i < n_ ? i : i - n_);
  }

  const Cols& X_;
  const Obs& obs_;
  const Cols& L_;
  const Obs& lobs_;
  const Camera& camera_;
  int n_;
  Eigen::Matrix3Xd U_, N_, l_, Lc_;  // bearings, plane normals, image lines, 3D line points
  std::vector<uint8_t> usable_;
};

void PointLineEstimator::generate(const int* s, std::vector<Pose>& models) const {
  int p[3], l[3], np = 0, nl = 0;  // the sample split as split() does, on the stack (per sample)
  for (int k = 0; k < 3; ++k) {
    if (s[k] < n_)
      p[np++] = s[k];
    else
      l[nl++] = s[k] - n_;
  }
  Eigen::Matrix<double, 3, 6> Xs, Ls;
  Eigen::Matrix3d Us, Ns;
  for (int k = 0; k < np; ++k) Xs.col(k) = X_.col(p[k]), Us.col(k) = U_.col(p[k]);
  for (int k = 0; k < nl; ++k)
    Ls.middleCols<2>(2 * k) = Lc_.middleCols<2>(2 * l[k]), Ns.col(k) = N_.col(l[k]);
  std::vector<Pose> all;
  if (np == 3) all = p3p(Xs.leftCols<3>(), Us);
  if (np == 2) all = p2p1l(Xs.leftCols<2>(), Us.leftCols<2>(), Ls.leftCols<2>(), Ns.col(0));
  if (np == 1) all = p1p2l(Xs.col(0), Us.col(0), Ls.leftCols<4>(), Ns.leftCols<2>());
  if (np == 0) all = p3l(Ls, Ns);
  models.clear();
  const PointLineResidual r = residual();
  for (const Pose& m : all) {
    bool front = true;  // the sample's data in front (its points along their rays)
    for (int k = 0; k < 3; ++k) front = front && std::isfinite(r(s[k], m));
    if (front) models.push_back(m);
  }
}

bool PointLineEstimator::solve(const std::vector<int>& idx, const SolveOptions& opt, Pose& pose,
                               PnPResult* out) const {
  if (idx.size() < 3) return false;
  std::vector<int> p, l;
  split(idx, p, l);
  const Eigen::VectorXd none;
  PnPResult r =
      solve_pnpl(gather(X_, p, 1), gather(U_, p, 1), gather(Lc_, l, 2), gather(N_, l, 1), none, none, opt);
  if (!(r.R.allFinite() && r.t.allFinite())) return false;
  pose.R = r.R;
  pose.t = r.t;
  if (out) *out = std::move(r);
  return true;
}

bool PointLineEstimator::refine(const std::vector<int>& idx, const RefineOptions& opt, Pose& pose) const {
  std::vector<int> p, l;
  split(idx, p, l);
  const Eigen::VectorXd none;
  const RefineResult r = refine_pnpl_lm(gather(X_, p, 1), gather(obs_, p, 1), gather(Lc_, l, 2),
                                        gather(lobs_, l, 2), camera_, pose.R, pose.t, opt, none, none);
  if (!(r.R.allFinite() && r.t.allFinite())) return false;
  pose.R = r.R;
  pose.t = r.t;
  return true;
}

// The counts and values of the data (throws InvalidInput naming the argument).
void check_input(const Cols& X, const Obs& obs, const Cols& L, const Obs& lobs, const Camera& camera) {
  const Eigen::Index n = X.cols(), m = L.cols() / 2, d = camera.observation_dim();
  if (L.cols() % 2 != 0) throw InvalidInput("lines3d: expected two points per line");
  if (n + m < 3)
    throw InvalidInput("points3d: need at least 3 points and lines together, got " + std::to_string(n + m));
  if (obs.cols() != n || (n > 0 && obs.rows() != d))
    throw InvalidInput("points2d: expected " + std::to_string(n) + " observations of dimension " +
                       std::to_string(d));
  if (lobs.cols() != 2 * m || (m > 0 && lobs.rows() != d))
    throw InvalidInput("lines2d: expected " + std::to_string(m) + " segments of two ends of dimension " +
                       std::to_string(d));
  if (!X.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!L.allFinite()) throw InvalidInput("lines3d: contains NaN or infinite values");
  if (!obs.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
  if (!lobs.allFinite()) throw InvalidInput("lines2d: contains NaN or infinite values");
  for (Eigen::Index j = 0; j < m; ++j)
    if (L.col(2 * j) == L.col(2 * j + 1))
      throw InvalidInput("lines3d: line " + std::to_string(j) + " has two equal points");
}

}  // namespace

}  // namespace detail

RansacResult estimate_pnpl_ransac(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                  const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                  const Eigen::Ref<const Eigen::MatrixXd>& line_observations,
                                  const Camera& camera, const RansacOptions& options) {
  camera.validate();
  detail::check_input(points3d, observations, lines3d, line_observations, camera);
  // the options' checks (the data's are done): every datum stands as a point
  const Eigen::Matrix3Xd stand_in = Eigen::Matrix3Xd::Zero(3, points3d.cols() + lines3d.cols() / 2);
  detail::check_ransac_input(stand_in, stand_in.cols(), options);
  const detail::PointLineEstimator est(points3d, observations, lines3d, line_observations, camera);
  return detail::lo_ransac(est, options);
}

}  // namespace sospnp
