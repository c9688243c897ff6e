// One Levenberg-Marquardt for every pose geometry (docs/refinement.md): the pose (R, t) with
// R = exp([w]x) R0, t = t0 + dt, over a residual block, with robust losses (iteratively
// reweighted normal equations), per-item weights and the Gauss-Newton covariance.
//
// A residual block is a set of n items, each with a weight and a 2-vector residual of the pose
// (a point through a camera model, a point through a rig camera; a line's two endpoint
// distances to its observed image line fits the same shape). Its one method evaluates a chunk
// of consecutive items at a pose:
//
//   Eigen::Index size() const;
//   double weight(Eigen::Index i) const;
//   // items [b, b + m), m <= kChunk: r (2m doubles), J (12m doubles, each item's 2x6 d r / d (w, dt)
//   // column-major; only if J != nullptr), in[j] = whether item b + j is in its valid domain
//   // (its r and J are then finite; otherwise they are not read).
//   void evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
//                 double* r, double* J, unsigned char* in) const;
//
// The loop evaluates a trial pose with its Jacobian in one pass (an accepted step's normal
// equations are the next iteration's), on stack chunks: no heap allocation, 6x6 fixed-size
// normal equations.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "sos/gram.h"
#include "sospnp/errors.h"
#include "sospnp/refine.h"
#include "sospnp/types.h"

namespace sospnp {
namespace lm {

constexpr int kChunk = 64;

inline Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return S;
}

// The robust loss rho of the squared residual norm s, and rho'(s) (the IRLS weight).
inline double rho(Loss loss, double s, double c) {
  switch (loss) {
    case Loss::kNone: return s;
    case Loss::kHuber: {
      const double e = std::sqrt(s);
      return e <= c ? s : 2 * c * e - c * c;
    }
    case Loss::kCauchy: return c * c * std::log1p(s / (c * c));
  }
  return s;
}

inline double rho_prime(Loss loss, double s, double c) {
  switch (loss) {
    case Loss::kNone: return 1.0;
    case Loss::kHuber: {
      const double e = std::sqrt(s);
      return e <= c ? 1.0 : c / e;
    }
    case Loss::kCauchy: return 1.0 / (1.0 + s / (c * c));
  }
  return 1.0;
}

// The weights' one check (n entries, finite, >= 0); empty means all 1.
inline void check_weights(const Eigen::Ref<const Eigen::VectorXd>& w, Eigen::Index n) {
  if (w.size() == 0) return;
  if (w.size() != n)
    throw InvalidInput("weights: expected " + std::to_string(n) + " entries (one per point), got " +
                       std::to_string(w.size()));
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(w[i] >= 0) || !std::isfinite(w[i])) throw InvalidInput("weights: must be finite and >= 0");
}

// Sums of one evaluation: over the items in the domain (next), and over those of them in `active`
// (the set the cost is compared on) with whether an active item left the domain.
struct Sums {
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  double f = 0;        // sum w_i rho(s_i)
  double sumsq = 0;    // sum s_i (unweighted, for the RMS)
  int n_in = 0;        // items in the domain
  int n_positive = 0;  // of them with w_i > 0
};

// rho and rho' with the loss fixed at compile time (the per-item loop has no switch).
template <Loss L>
inline double rho_of(double s, double c) {
  if constexpr (L == Loss::kNone) return s;
  return rho(L, s, c);
}
template <Loss L>
inline double rho_prime_of(double s, double c) {
  if constexpr (L == Loss::kNone) return 1.0;
  return rho_prime(L, s, c);
}

// The upper half of the normal equations (21 entries, row by row) and the gradient, accumulated
// in two lanes (lane k: the terms of residual row k of each item, in the item order; summed at
// the end), the loop over the 21 entries unrolled so that the compiler pairs the lanes.
struct Accumulator {
  double h[21][2] = {};
  double g[6][2] = {};
  // item J (column-major 2x6), IRLS weight wi, residual (r0, r1)
  void add(const double* J, double wi, double r0, double r1) {
    static constexpr int ka[21] = {0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 4, 4, 5};
    static constexpr int ke[21] = {0, 1, 2, 3, 4, 5, 1, 2, 3, 4, 5, 2, 3, 4, 5, 3, 4, 5, 4, 5, 5};
    double u[12];
    for (int k = 0; k < 12; ++k) u[k] = wi * J[k];
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC unroll 21
#endif
    for (int k = 0; k < 21; ++k) {
      h[k][0] += u[2 * ka[k]] * J[2 * ke[k]];
      h[k][1] += u[2 * ka[k] + 1] * J[2 * ke[k] + 1];
    }
    for (int a = 0; a < 6; ++a) {
      g[a][0] += u[2 * a] * r0;
      g[a][1] += u[2 * a + 1] * r1;
    }
  }
  void write(Eigen::Matrix<double, 6, 6>* H, Eigen::Matrix<double, 6, 1>* gv) const {
    int k = 0;
    for (int a = 0; a < 6; ++a) {
      (*gv)[a] = g[a][0] + g[a][1];
      for (int e = a; e < 6; ++e, ++k) (*H)(a, e) = (*H)(e, a) = h[k][0] + h[k][1];
    }
  }
};

// evaluate() for one loss.
template <Loss L, class Block>
Sums evaluate_loss(const Block& b, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double c,
                   bool jacobian, unsigned char* mask, const unsigned char* active, double* f_active,
                   bool* left) {
  Sums s;
  double fa = 0, f = 0, sumsq = 0;
  int n_in = 0, n_positive = 0;
  bool out = false;
  Accumulator acc;
  double r[2 * kChunk];
  double J[12 * kChunk];
  unsigned char in[kChunk];
  const Eigen::Index n = b.size();
  for (Eigen::Index b0 = 0; b0 < n; b0 += kChunk) {
    const int m = static_cast<int>(std::min<Eigen::Index>(kChunk, n - b0));
    b.evaluate(b0, m, R, t, r, jacobian ? J : nullptr, in);
    for (int j = 0; j < m; ++j) {
      const Eigen::Index i = b0 + j;
      mask[i] = in[j];
      if (!in[j]) {
        if (active && active[i]) out = true;
        continue;
      }
      const double r0 = r[2 * j], r1 = r[2 * j + 1];
      const double sq = r0 * r0 + r1 * r1;
      const double w = b.weight(i);
      const double fi = w * rho_of<L>(sq, c);
      f += fi;
      sumsq += sq;
      ++n_in;
      if (w > 0) ++n_positive;
      if (active && active[i]) fa += fi;
      if (jacobian && w > 0) acc.add(J + 12 * j, w * rho_prime_of<L>(sq, c), r0, r1);
    }
  }
  s.f = f;
  s.sumsq = sumsq;
  s.n_in = n_in;
  s.n_positive = n_positive;
  if (jacobian) acc.write(&s.H, &s.g);
  if (f_active) *f_active = fa;
  if (left) *left = out;
  return s;
}

// One pass over the block at (R, t). mask (n bytes) is written with the domain mask. With
// `active` (the previous mask), f_active sums the cost over the active items and left is true if
// any active item is outside the domain at (R, t).
template <class Block>
Sums evaluate(const Block& b, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const RefineOptions& opt,
              bool jacobian, unsigned char* mask, const unsigned char* active, double* f_active, bool* left) {
  const double c = opt.loss_scale;
  switch (opt.loss) {
    case Loss::kHuber: return evaluate_loss<Loss::kHuber>(b, R, t, c, jacobian, mask, active, f_active, left);
    case Loss::kCauchy:
      return evaluate_loss<Loss::kCauchy>(b, R, t, c, jacobian, mask, active, f_active, left);
    case Loss::kNone: break;
  }
  return evaluate_loss<Loss::kNone>(b, R, t, c, jacobian, mask, active, f_active, left);
}

inline double rms_of(const Sums& s) {
  return s.n_in > 0 ? std::sqrt(s.sumsq / s.n_in) : std::numeric_limits<double>::infinity();
}

inline Eigen::Matrix3d orthonormal(const Eigen::Matrix3d& R) {
  return detail::quaternion_to_rotation(detail::rotation_to_quaternion(R).normalized());
}

// The LM from (R0, t0). mask: n bytes of workspace (the one allocation, by the caller).
template <class Block>
RefineResult refine(const Block& b, const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                    const RefineOptions& opt, unsigned char* mask, unsigned char* trial_mask) {
  if (opt.loss != Loss::kNone && !(opt.loss_scale > 0 && std::isfinite(opt.loss_scale)))
    throw InvalidInput("loss_scale: must be positive and finite");
  if (opt.max_iterations < 1) throw InvalidInput("max_iterations: must be >= 1");
  if (!R0.allFinite() || !t0.allFinite()) throw InvalidInput("refine: initial pose is not finite");
  RefineResult res;
  Eigen::Matrix3d R = R0;
  Eigen::Vector3d t = t0;
  Sums cur = evaluate(b, R, t, opt, true, mask, nullptr, nullptr, nullptr);
  res.initial_rms = rms_of(cur);
  auto finish = [&](const Sums& s) {
    res.R = R;
    res.t = t;
    res.q = detail::rotation_to_quaternion(R);
    res.rms = rms_of(s);
    res.cost = s.f;
    res.n_used = s.n_in;
    res.n_skipped = static_cast<int>(b.size()) - s.n_in;
    res.converged = res.status == RefineStatus::kConverged;
    return res;
  };
  if (cur.n_positive < 3) {
    res.status = RefineStatus::kNothingToRefine;
    return finish(cur);
  }
  res.status = RefineStatus::kMaxIterations;
  double lambda = 1e-4;
  const Eigen::Index n = b.size();
  for (int it = 0; it < opt.max_iterations; ++it) {
    res.iterations = it + 1;
    const double gscale = std::sqrt(cur.H.diagonal().sum() * std::max(cur.f, 1e-300));
    if (cur.g.norm() <= opt.gradient_tolerance * gscale) {
      res.status = RefineStatus::kConverged;
      break;
    }
    const Eigen::Matrix<double, 6, 1> dfloor = cur.H.diagonal().cwiseMax(1e-12 * cur.H.diagonal().maxCoeff());
    bool accepted = false, stop = false;
    while (lambda < 1e16) {
      Eigen::Matrix<double, 6, 6> A = cur.H;
      A.diagonal() += lambda * dfloor;
      const Eigen::Matrix<double, 6, 1> d = -A.ldlt().solve(cur.g);
      if (!d.allFinite()) {
        lambda *= 10;
        continue;
      }
      // a step below the tolerance (as the damping grows, every later one is smaller): converged
      // here, without spending a pass on it
      if (d.head<3>().norm() <= opt.step_tolerance &&
          d.tail<3>().norm() <= opt.step_tolerance * (1 + t.norm())) {
        stop = true;
        break;
      }
      const Eigen::Matrix3d Rn = orthonormal(so3_exp(d.head<3>()) * R);
      const Eigen::Vector3d tn = t + d.tail<3>();
      double fa = 0;
      bool left = false;
      const Sums next = evaluate(b, Rn, tn, opt, true, trial_mask, mask, &fa, &left);
      // compared on the items used at the current pose; a step that pushes one out is refused
      if (!left && fa <= cur.f) {
        const bool no_gain = cur.f - fa <= 1e-16 * cur.f;
        R = Rn;
        t = tn;
        std::copy(trial_mask, trial_mask + n, mask);
        cur = next;  // items re-entering the domain count from here on
        lambda = std::max(lambda / 10, 1e-12);
        accepted = true;
        stop = no_gain && d.norm() < 1e-10 * (1 + t.norm());
        break;
      }
      lambda *= 10;
    }
    if (!accepted || stop) {  // converged: no step lowers the cost, or the step is below tolerance
      res.status = RefineStatus::kConverged;
      break;
    }
  }
  return finish(cur);
}

// sigma^2 (J^T W J)^-1 at (R, t) over the items in the domain (infinite if singular).
template <class Block>
Eigen::Matrix<double, 6, 6> covariance(const Block& b, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                                       double sigma, unsigned char* mask) {
  if (!(sigma > 0) || !std::isfinite(sigma)) throw InvalidInput("sigma_px: must be positive and finite");
  const Sums s = evaluate(b, R, t, RefineOptions(), true, mask, nullptr, nullptr, nullptr);
  Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(s.H);
  if (!lu.isInvertible())
    return Eigen::Matrix<double, 6, 6>::Constant(std::numeric_limits<double>::infinity());
  return sigma * sigma * lu.inverse();
}

// RMS over all items; infinite if any is outside its domain.
template <class Block>
double rms_all(const Block& b, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, unsigned char* mask) {
  if (b.size() == 0) return 0.0;
  const Sums s = evaluate(b, R, t, RefineOptions(), false, mask, nullptr, nullptr, nullptr);
  if (s.n_in < b.size()) return std::numeric_limits<double>::infinity();
  return std::sqrt(s.sumsq / static_cast<double>(b.size()));
}

// ---- the residual blocks ---------------------------------------------------------------------

// Points observed through cameras: one camera (cam_index == nullptr, no extrinsics), or the
// cameras of a rig (observation i in camera cam_index[i] with x_cam = R_k (R X + t) + t_k).
// Pixel cameras: r = project_k(P) - x_i in the camera's domain; bearing cameras: the tangent-plane
// coordinates of normalize(P) at the observed bearing, in the observed ray's half-space.
class ProjectionBlock {
 public:
  ProjectionBlock(const Eigen::Ref<const Eigen::Matrix3Xd>& X, const Eigen::Ref<const Eigen::MatrixXd>& obs,
                  const Camera* cameras, const Pose* cam_from_rig, const int* cam_index,
                  const Eigen::Ref<const Eigen::VectorXd>& weights)
      : X_(X), obs_(obs), cams_(cameras), poses_(cam_from_rig), index_(cam_index), w_(weights) {}

  Eigen::Index size() const { return X_.cols(); }
  double weight(Eigen::Index i) const { return w_.size() ? w_[i] : 1.0; }
  void evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                double* J, unsigned char* in) const;

 private:
  void evaluate_pixels(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                       double* J, unsigned char* in) const;
  Eigen::Ref<const Eigen::Matrix3Xd> X_;
  Eigen::Ref<const Eigen::MatrixXd> obs_;
  const Camera* cams_;
  const Pose* poses_;
  const int* index_;
  Eigen::Ref<const Eigen::VectorXd> w_;
};

}  // namespace lm
}  // namespace sospnp
