// The two pose estimators of the LO-RANSAC (estimation/lo_ransac.h): the central camera (P3P
// models, residual through the camera model) and the camera rig (gP3P models, residual in each
// observation's own camera). Both: a point behind its camera (against the observed ray) is never
// an inlier, the re-solve is the certified solver (solve_pnp, solve_generalized_pnp) and the
// refinement the public LM (refine_pose_lm, refine_generalized_pose_lm).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "estimation/lo_ransac.h"
#include "sospnp/camera.h"
#include "sospnp/rig.h"

namespace sospnp::detail {

constexpr double kNoResidual = std::numeric_limits<double>::infinity();

// Camera::project of the pinhole model inline (the same operations, so the same bits): the
// scoring loops call it for every datum of every model, where the out-of-line call and its
// model dispatch cost about as much as the residual itself. `on` false for other models.
struct PinholeProjection {
  bool on = false;
  double fx = 0, fy = 0, cx = 0, cy = 0, skew = 0;

  static PinholeProjection of(const Camera& c) {
    if (c.model != CameraModel::kPinhole) return {};
    return {true, c.fx, c.fy, c.cx, c.cy, c.skew};
  }
  Eigen::Vector2d operator()(const Eigen::Vector3d& P) const {
    if (!(P[2] > 0)) return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
    const double x = P[0] / P[2], y = P[1] / P[2];
    return Eigen::Vector2d(u(x, y), v(y));
  }
  // The pixel of the normalised point (x, y): its two coordinates.
  double u(double x, double y) const { return fx * x + skew * y + cx; }
  double v(double y) const { return fy * y + cy; }
};

// A pose's twelve entries as scalars, for the block loops: apply() is R X + t summed as Eigen's
// product does (the last row as r20 x0 + (r21 x1 + r22 x2)), so the blocks' values are the bits of
// the per-datum residuals'.
struct ScalarPose {
  double r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2;

  explicit ScalarPose(const Pose& p)
      : r00(p.R(0, 0)),
        r01(p.R(0, 1)),
        r02(p.R(0, 2)),
        r10(p.R(1, 0)),
        r11(p.R(1, 1)),
        r12(p.R(1, 2)),
        r20(p.R(2, 0)),
        r21(p.R(2, 1)),
        r22(p.R(2, 2)),
        t0(p.t[0]),
        t1(p.t[1]),
        t2(p.t[2]) {}
  void apply(double x0, double x1, double x2, double& y0, double& y1, double& y2) const {
    y0 = r00 * x0 + r01 * x1 + r02 * x2 + t0;
    y1 = r10 * x0 + r11 * x1 + r12 * x2 + t1;
    y2 = r20 * x0 + (r21 * x1 + r22 * x2) + t2;
  }
};

// CentralResidual for the pinhole camera over blocks of points (structure of arrays, the
// branches as masks, so that the compiler vectorises a block): the same operations per point
// (R X + t summed as Eigen's product does), so the same values.
class PinholePoints {
 public:
  static constexpr int kBlock = 16;

  PinholePoints(const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Matrix3Xd& U,
                const Eigen::Ref<const Eigen::MatrixXd>& obs, const uint8_t* usable,
                const PinholeProjection& k)
      : n_(static_cast<int>(X.cols())), k_(k) {
    for (auto* v : {&X0_, &X1_, &X2_, &U0_, &U1_, &U2_, &O0_, &O1_, &ok_}) v->resize(n_);
    for (int i = 0; i < n_; ++i) {
      X0_[i] = X(0, i), X1_[i] = X(1, i), X2_[i] = X(2, i);
      U0_[i] = U(0, i), U1_[i] = U(1, i), U2_[i] = U(2, i);
      O0_[i] = obs(0, i), O1_[i] = obs(1, i);
      ok_[i] = usable[i] ? 1.0 : 0.0;
    }
  }

  // e[c]: CentralResidual's value of point i0 + c (cnt <= kBlock).
  void residuals(const Pose& p, int i0, int cnt, double* __restrict e) const {
    const ScalarPose s(p);
    const PinholeProjection k = k_;
    const double *X0 = X0_.data() + i0, *X1 = X1_.data() + i0, *X2 = X2_.data() + i0;
    const double *U0 = U0_.data() + i0, *U1 = U1_.data() + i0, *U2 = U2_.data() + i0;
    const double *O0 = O0_.data() + i0, *O1 = O1_.data() + i0, *ok = ok_.data() + i0;
    for (int c = 0; c < cnt; ++c) {
      double P0, P1, P2;
      s.apply(X0[c], X1[c], X2[c], P0, P1, P2);
      const double along = P0 * U0[c] + P1 * U1[c] + P2 * U2[c];
      const double x = P0 / P2, y = P1 / P2;
      const double du = k.u(x, y) - O0[c], dv = k.v(y) - O1[c];
      const double sq = du * du + dv * dv;
      const bool in = (ok[c] != 0) & (along > 0) & (P2 > 0) & (sq - sq == 0);
      e[c] = in ? sq : kNoResidual;
    }
  }

  // Calls f(i0, cnt, e) for the blocks in order (e[c]: point i0 + c); stops when f returns false.
  template <class F>
  void for_blocks(const Pose& p, F&& f) const {
    alignas(64) double e[kBlock];
    for (int i0 = 0; i0 < n_; i0 += kBlock) {
      const int cnt = std::min(kBlock, n_ - i0);
      residuals(p, i0, cnt, e);
      if (!f(i0, cnt, e)) return;
    }
  }

 private:
  int n_;
  PinholeProjection k_;
  std::vector<double> X0_, X1_, X2_, U0_, U1_, U2_, O0_, O1_, ok_;
};

// MsacEstimator's score and inliers over the blocks of B (B::for_blocks(pose, f): PinholePoints,
// pnpl_ransac.cc's PinholeBlocks). The early exit is checked per block: the sum only grows, so
// the result is the same.
template <class B>
double block_score(const B& b, const Pose& pose, double th2, double bound) {
  double s = 0;
  bool over = false;
  b.for_blocks(pose, [&](int, int cnt, const double* e) {
    for (int c = 0; c < cnt; ++c) s += e[c] < th2 ? e[c] : th2;
    over = s > bound;
    return !over;
  });
  return over ? std::numeric_limits<double>::infinity() : s;
}
template <class B>
void block_inliers(const B& b, const Pose& pose, double th2, std::vector<int>& out) {
  out.clear();
  b.for_blocks(pose, [&](int i0, int cnt, const double* e) {
    for (int c = 0; c < cnt; ++c)
      if (e[c] <= th2) out.push_back(i0 + c);
    return true;
  });
}

// An MSAC estimator that scores by the blocks of B (block_score) where its constructor set
// them (the pinhole camera), else point by point (MsacEstimator).
template <class Derived, class B>
class BlockMsacEstimator : public MsacEstimator<Derived> {
 public:
  double score(const Pose& pose, double th2, double bound) const override {
    return blocks_ ? block_score(*blocks_, pose, th2, bound)
                   : MsacEstimator<Derived>::score(pose, th2, bound);
  }
  void inliers(const Pose& pose, double th2, std::vector<int>& out) const override {
    if (blocks_)
      block_inliers(*blocks_, pose, th2, out);
    else
      MsacEstimator<Derived>::inliers(pose, th2, out);
  }

 protected:
  std::optional<B> blocks_;  // the pinhole camera's scoring
};

// The residuals over plain pointers: MsacEstimator copies one into a local before its point
// loops, where the compiler keeps its fields in registers (the estimator's own members would be
// reloaded after every out-of-line camera call).
//
// Squared error of point i (pixels^2, or rad^2 for bearings); infinity if it cannot be projected
// or lies behind the camera (its depth along the observed ray is <= 0: a pinhole projects a
// mirrored scene onto the same pixels, so without this a pose with every point behind could
// score as well as the true one).
struct CentralResidual {
  const double* X;  // 3D points, column stride xs
  Eigen::Index xs;
  const double* obs;  // observations, column stride os
  Eigen::Index os;
  const double* U;  // observed bearings, 3 x n
  const uint8_t* usable;
  const Camera* camera;
  bool bearing;
  PinholeProjection pinhole;

  double operator()(int i, const Pose& p) const {
    if (!usable[i]) return kNoResidual;
    const Eigen::Map<const Eigen::Vector3d> u(U + 3 * i);
    const Eigen::Vector3d P = p.R * Eigen::Map<const Eigen::Vector3d>(X + xs * i) + p.t;
    const double along = P.dot(u);
    if (!(along > 0)) return kNoResidual;
    if (bearing) {
      const double ang = std::atan2(P.cross(u).norm(), along);
      return ang * ang;
    }
    const Eigen::Vector2d px = pinhole.on ? pinhole(P) : camera->project(P);
    const double s = (px - Eigen::Map<const Eigen::Vector2d>(obs + os * i)).squaredNorm();
    return std::isfinite(s) ? s : kNoResidual;
  }

  // Over the estimator's arrays (X, obs: columns; U: the bearings; usable: one flag a point).
  static CentralResidual of(const Eigen::Ref<const Eigen::Matrix3Xd>& X,
                            const Eigen::Ref<const Eigen::MatrixXd>& obs, const Eigen::Matrix3Xd& U,
                            const std::vector<uint8_t>& usable, const Camera& camera) {
    return {X.data(),
            X.outerStride(),
            obs.data(),
            obs.outerStride(),
            U.data(),
            usable.data(),
            &camera,
            camera.is_bearing(),
            PinholeProjection::of(camera)};
  }
};

// As CentralResidual, in observation i's own camera.
struct RigResidual {
  const double* X;
  Eigen::Index xs;
  const double* obs;
  Eigen::Index os;
  const int* cam;  // camera index per observation, stride cs
  Eigen::Index cs;
  const Pose* cam_from_rig;
  const Camera* cameras;
  const double* Ucam;  // observed bearings in each observation's camera frame, 3 x n
  const uint8_t* usable;

  double operator()(int i, const Pose& p) const {
    if (!usable[i]) return kNoResidual;
    const int k = cam[cs * i];
    const Pose& ck = cam_from_rig[k];
    const Eigen::Map<const Eigen::Vector3d> u(Ucam + 3 * i);
    const Eigen::Vector3d P = ck.R * (p.R * Eigen::Map<const Eigen::Vector3d>(X + xs * i) + p.t) + ck.t;
    const double along = P.dot(u);
    if (!(along > 0)) return kNoResidual;  // behind its camera, against the observed ray
    const Camera& c = cameras[k];
    if (c.is_bearing()) {
      const double ang = std::atan2(P.cross(u).norm(), along);
      return ang * ang;
    }
    const double s = (c.project(P) - Eigen::Map<const Eigen::Vector2d>(obs + os * i)).squaredNorm();
    return std::isfinite(s) ? s : kNoResidual;
  }
};

class CentralEstimator final : public BlockMsacEstimator<CentralEstimator, PinholePoints> {
 public:
  // observations: 2 x n pixels through `camera`, or 3 x n bearings for the bearing camera.
  CentralEstimator(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                   const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera);

  int num_data() const override { return static_cast<int>(X_.cols()); }
  bool usable(int i) const override { return usable_[i] != 0; }
  Eigen::Vector3d point(int i) const override { return X_.col(i); }
  void generate(const int* sample, std::vector<Pose>& models) const override;
  bool solve(const std::vector<int>& idx, const SolveOptions& options, Pose& pose,
             PnPResult* result) const override;
  bool refine(const std::vector<int>& idx, const RefineOptions& options, Pose& pose) const override;
  double rms(const std::vector<int>& idx, const Pose& pose) const override;

  CentralResidual residual() const { return CentralResidual::of(X_, obs_, U_, usable_, camera_); }

 private:
  const Eigen::Ref<const Eigen::Matrix3Xd>& X_;
  const Eigen::Ref<const Eigen::MatrixXd>& obs_;
  const Camera& camera_;
  Eigen::Matrix3Xd U_;  // observed bearings
  std::vector<uint8_t> usable_;
};

class RigEstimator final : public MsacEstimator<RigEstimator> {
 public:
  RigEstimator(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
               const Eigen::Ref<const Eigen::MatrixXd>& observations,
               const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig);

  int num_data() const override { return static_cast<int>(X_.cols()); }
  bool usable(int i) const override { return usable_[i] != 0; }
  Eigen::Vector3d point(int i) const override { return X_.col(i); }
  // gP3P models; a model putting a sampled point behind its camera is left out (gP3P's depths
  // are positive along the rays in the rig frame, which says nothing of each camera's side).
  void generate(const int* sample, std::vector<Pose>& models) const override;
  bool solve(const std::vector<int>& idx, const SolveOptions& options, Pose& pose,
             PnPResult* result) const override;
  bool refine(const std::vector<int>& idx, const RefineOptions& options, Pose& pose) const override;
  double rms(const std::vector<int>& idx, const Pose& pose) const override;

  RigResidual residual() const {
    return {X_.data(),
            X_.outerStride(),
            obs_.data(),
            obs_.outerStride(),
            cam_.data(),
            cam_.innerStride(),
            rig_.cam_from_rig.data(),
            rig_.cameras.data(),
            Ucam_.data(),
            usable_.data()};
  }

 private:
  const Eigen::Ref<const Eigen::Matrix3Xd>& X_;
  const Eigen::Ref<const Eigen::MatrixXd>& obs_;
  const Eigen::Ref<const Eigen::VectorXi>& cam_;
  const Rig& rig_;
  Eigen::Matrix3Xd C_, U_;  // rays in the rig frame: origins, bearings
  Eigen::Matrix3Xd Ucam_;   // observed bearings in each observation's camera frame
  std::vector<uint8_t> usable_;
};

}  // namespace sospnp::detail
