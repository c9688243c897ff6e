// Generalized (multi-camera) PnP: gP3P exactness, the generalized cost against Eq. (1) with
// origins evaluated directly, equivalence with solve_pnp when all origins coincide, degenerate
// inputs, and 1000+ random rigs against an independent many-start minimum of the rig cost
// (Levenberg-Marquardt on (R, t) from random rotations, written here from the raw rays).
#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "geometry/generalized_cost.h"
#include "harness.h"
#include "simd/dispatch.h"
#include "sospnp/generalized.h"
#include "sospnp/gp3p.h"
#include "sospnp/p3p.h"
#include "sospnp/rig.h"
#include "sospnp/solve_pnp.h"

using namespace sospnp;
using sospnp_test::g_fail;

namespace {

struct RigScene {
  Eigen::Matrix3Xd X, U, C;  // world points, rig-frame bearings, rig-frame origins
  Eigen::Matrix3d R;         // rig_from_world
  Eigen::Vector3d t;
  std::vector<Pose> cam_from_rig;
  std::vector<int> cam;
  int n_random = 0;
};

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> nd(0, 1);
  return detail::quaternion_to_rotation(Eigen::Vector4d(nd(rng), nd(rng), nd(rng), nd(rng)));
}

Eigen::Matrix3d rot_y(double a) {
  Eigen::Matrix3d R;
  R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return R;
}

// 2-4 cameras within a 1 m cube, yawed up to +-60 deg; points 4-10 m in front of a random
// camera (in its field of view, |x/z|, |y/z| < 0.5), pixels at f = 800 with Gaussian noise;
// a share of the rays replaced by random rays in that camera's field of view.
RigScene make_rig(std::mt19937& rng, int n, double noise_px, double random_share, int n_cams = 0) {
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> nd(0, 1);
  RigScene s;
  if (n_cams == 0) n_cams = 2 + static_cast<int>(u01(rng) * 3) % 3;
  for (int k = 0; k < n_cams; ++k) {
    Pose p;
    p.R = rot_y((u01(rng) - 0.5) * 2.0 * M_PI / 3.0);
    const Eigen::Vector3d c(u01(rng) - 0.5, u01(rng) - 0.5, u01(rng) - 0.5);
    p.t = -p.R * c;
    s.cam_from_rig.push_back(p);
  }
  s.R = random_rotation(rng);
  s.t = Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
  s.X.resize(3, n);
  s.U.resize(3, n);
  s.C.resize(3, n);
  for (int i = 0; i < n; ++i) {
    const int k = i < n_cams ? i : static_cast<int>(u01(rng) * n_cams) % n_cams;
    s.cam.push_back(k);
    const Pose& p = s.cam_from_rig[k];
    const double z = 4 + 6 * u01(rng);
    const Eigen::Vector3d xc((u01(rng) - 0.5) * z, (u01(rng) - 0.5) * z, z);
    const Eigen::Vector3d xr = p.R.transpose() * (xc - p.t);
    s.X.col(i) = s.R.transpose() * (xr - s.t);
    Eigen::Vector2d px(800 * xc.x() / xc.z() + noise_px * nd(rng),
                       800 * xc.y() / xc.z() + noise_px * nd(rng));
    if (u01(rng) < random_share) {
      px = Eigen::Vector2d((u01(rng) - 0.5) * 800, (u01(rng) - 0.5) * 800);
      ++s.n_random;
    }
    s.U.col(i) = p.R.transpose() * Eigen::Vector3d(px.x() / 800, px.y() / 800, 1.0).normalized();
    s.C.col(i) = -p.R.transpose() * p.t;
  }
  return s;
}

// ---- the oracle: written from the raw rays, none of sospnp's cost code ------------------------
Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return S;
}
Eigen::Matrix3d expm_so3(const Eigen::Vector3d& w) {
  const double th = w.norm();
  const Eigen::Matrix3d W = skew(w);
  if (th < 1e-12) return Eigen::Matrix3d::Identity() + W;
  return Eigen::Matrix3d::Identity() + std::sin(th) / th * W + (1 - std::cos(th)) / (th * th) * W * W;
}
struct Oracle {
  std::vector<Eigen::Matrix3d> Q;
  const RigScene& s;
  explicit Oracle(const RigScene& sc) : s(sc) {
    for (int i = 0; i < s.X.cols(); ++i) {
      const Eigen::Vector3d u = s.U.col(i).normalized();
      Q.push_back(Eigen::Matrix3d::Identity() - u * u.transpose());
    }
  }
  Eigen::Vector3d best_t(const Eigen::Matrix3d& R) const {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < Q.size(); ++i) {
      A += Q[i];
      b += Q[i] * (s.C.col(i) - R * s.X.col(i));
    }
    return A.ldlt().solve(b);
  }
  double cost(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const {
    double e = 0;
    for (size_t i = 0; i < Q.size(); ++i) e += (Q[i] * (R * s.X.col(i) + t - s.C.col(i))).squaredNorm();
    return e;
  }
  // LM on (w, t) from R0.
  double local_min(Eigen::Matrix3d R) const {
    Eigen::Vector3d t = best_t(R);
    double f = cost(R, t), lambda = 1e-3;
    for (int it = 0; it < 200; ++it) {
      Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
      for (size_t i = 0; i < Q.size(); ++i) {
        const Eigen::Vector3d RX = R * s.X.col(i);
        const Eigen::Vector3d r = Q[i] * (RX + t - s.C.col(i));
        Eigen::Matrix<double, 3, 6> J;
        J.leftCols<3>() = -Q[i] * skew(RX);
        J.rightCols<3>() = Q[i];
        H += J.transpose() * J;
        g += J.transpose() * r;
      }
      bool ok = false;
      while (lambda < 1e12) {
        Eigen::Matrix<double, 6, 6> A = H;
        A.diagonal() *= 1 + lambda;
        const Eigen::Matrix<double, 6, 1> d = -A.ldlt().solve(g);
        const Eigen::Matrix3d Rn = expm_so3(d.head<3>()) * R;
        const Eigen::Vector3d tn = t + d.tail<3>();
        const double fn = cost(Rn, tn);
        if (fn <= f) {
          const bool small = f - fn <= 1e-15 * f;
          R = Rn;
          t = tn;
          f = fn;
          lambda = std::max(lambda * 0.3, 1e-9);
          ok = !small;
          break;
        }
        lambda *= 10;
      }
      if (!ok) break;
    }
    return f;
  }
  double many_start_min(std::mt19937& rng, int starts, const Eigen::Matrix3d* extra = nullptr) const {
    double best = extra ? local_min(*extra) : 1e300;
    for (int k = 0; k < starts; ++k) best = std::min(best, local_min(random_rotation(rng)));
    return best;
  }
};

// ---- tests ----------------------------------------------------------------------------------

void test_gp3p() {
  std::mt19937 rng(1);
  int exact = 0, found_true = 0, total = 0, max_sols = 0;
  double worst_res = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const RigScene s = make_rig(rng, 3, 0.0, 0.0, 3);
    const Eigen::Matrix3d X = s.X, U = s.U, C = s.C;
    const std::vector<Pose> sols = gp3p(X, U, C);
    ++total;
    max_sols = std::max<int>(max_sols, static_cast<int>(sols.size()));
    bool all_exact = !sols.empty(), has_true = false;
    for (const Pose& p : sols) {
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d u = U.col(i).normalized();
        const Eigen::Vector3d x = p.R * X.col(i) + p.t - C.col(i);
        const double res = (x - u * u.dot(x)).norm() / x.norm();
        worst_res = std::max(worst_res, res);
        all_exact = all_exact && res < 1e-8 && u.dot(x) > 0;
      }
      all_exact = all_exact && (p.R.transpose() * p.R - Eigen::Matrix3d::Identity()).norm() < 1e-10;
      has_true = has_true || ((p.R - s.R).norm() < 1e-7 && (p.t - s.t).norm() < 1e-6 * (1 + s.t.norm()));
    }
    exact += all_exact;
    found_true += has_true;
  }
  std::printf("gp3p: %d/%d all poses exact, true pose among them %d/%d, worst residual %.2e, max %d poses\n",
              exact, total, found_true, total, worst_res, max_sols);
  CHECK(exact == total, "every returned pose exact on noise-free triples: %d/%d", exact, total);
  CHECK(found_true == total, "the true pose among the solutions: %d/%d", found_true, total);
  CHECK(max_sols <= 8, "at most 8 poses: %d", max_sols);

  // All origins equal: the P3P solutions (same poses).
  int same = 0, central_total = 0;
  for (int trial = 0; trial < 300; ++trial) {
    RigScene s = make_rig(rng, 3, 0.0, 0.0, 1);
    const Eigen::Matrix3d X = s.X, U = s.U, C = s.C;
    const auto g = gp3p(X, U, C);
    // P3P in the camera frame: x_cam = R_c X + t_c with bearings in the rig frame and centre c.
    const auto p = p3p(X, U);
    ++central_total;
    bool match = g.size() == p.size();
    for (const Pose& a : p) {
      bool hit = false;
      for (const Pose& b : g)
        hit = hit || ((a.R - b.R).norm() < 1e-7 && (a.t + C.col(0) - b.t).norm() < 1e-6);
      match = match && hit;
    }
    same += match;
  }
  CHECK(same >= central_total - 3, "central gP3P = P3P: %d/%d", same, central_total);

  // Collinear points: no pose.
  Eigen::Matrix3d X;
  X << 0, 1, 2, 0, 1, 2, 5, 5, 5;
  CHECK(gp3p(X, Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Zero()).empty(), "collinear: no pose");
}

void test_cost_model() {
  std::mt19937 rng(2);
  double worst = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const RigScene s = make_rig(rng, 12, 2.0, 0.2);
    const auto gc = detail::build_generalized_cost(s.X, s.U, s.C, Eigen::VectorXd());
    const Oracle o(s);
    for (int k = 0; k < 5; ++k) {
      const Eigen::Vector4d q = detail::rotation_to_quaternion(random_rotation(rng));
      const Eigen::Matrix3d R = detail::quaternion_to_rotation(q);
      const double direct = o.cost(R, o.best_t(R));
      const double model = gc.cost.quartic.value(q) * gc.cost.to_input_units();
      const double via_t = o.cost(R, gc.translation(R));
      worst = std::max({worst, std::abs(direct - model) / direct, std::abs(via_t - direct) / direct});
    }
  }
  std::printf("generalized quartic vs Eq. (1) with origins: worst relative difference %.2e\n", worst);
  CHECK(worst < 1e-9, "quartic = Eq. (1) minimised over t: %.2e", worst);
}

// Every copy of the generalized per-point kernels (2 AVX-512 + FMA, 1 AVX2 + FMA, 0 the baseline,
// simd/dispatch.h set_simd_limit, which the rig's sums in build_cost's pass share) against long double
// sums point by point: the translation t(R), the quartic (Eq. (1) minimised over t) and Eq. (1) with its
// depths at (R, t), on n around the kernels' blocks of 8, weights with zeros, bearings of any length (extreme
// ones go point by point), strided columns (the same bits as packed) and a non-finite origin (flagged).
void test_kernel_copies() {
  using LD = long double;
  using Vec3L = Eigen::Matrix<LD, 3, 1>;
  using Mat3L = Eigen::Matrix<LD, 3, 3>;
  int checked = 0;
  double worst_t = 0, worst_q = 0, worst_e = 0;
  for (int limit = 2; limit >= 0; --limit) {
    detail::set_simd_limit(limit);  // the rig's sums run in build_cost's pass too
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u01(0, 1);
    for (int n : {3, 4, 7, 8, 9, 15, 16, 17, 63, 64, 65, 1000, 4099})
      for (int weighted = 0; weighted < 2; ++weighted) {
        RigScene s = make_rig(rng, n, 1.0, 0.1);
        Eigen::VectorXd w;
        if (weighted) {
          w = Eigen::VectorXd::NullaryExpr(n, [&] { return 0.1 + 2 * u01(rng); });
          for (int i = 1; i < n; i += 5) w[i] = 0;  // zero weights (the first point counts)
        }
        for (int i = 0; i < n; ++i) s.U.col(i) *= 0.5 + u01(rng);  // not unit
        if (n >= 8) {
          s.U.col(n / 2) *= 1e150;  // outside the kernels' range: point by point
          s.U.col(n - 1) *= 1e-150;
        }
        s.X.col(n / 3).array() += 1e3;  // the shift by the first point matters
        auto wt = [&](int i) -> LD { return weighted ? w[i] : 1.0L; };
        auto unit_l = [&](int i) -> Vec3L {
          const Eigen::Vector3d b = s.U.col(i) / s.U.col(i).cwiseAbs().maxCoeff();
          const Vec3L v = b.cast<LD>();
          return v / std::sqrt(v.squaredNorm());
        };
        const auto gc = detail::build_generalized_cost(s.X, s.U, s.C, w);
        CHECK(!gc.central && gc.origins_checked && gc.cost.values_checked, "n=%d copy %d: flags", n, limit);
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector4d q = detail::rotation_to_quaternion(k == 0 ? s.R : random_rotation(rng));
          const Eigen::Matrix3d R = detail::quaternion_to_rotation(q);
          const Eigen::Matrix<LD, 3, 3> RL = R.cast<LD>();
          Mat3L A = Mat3L::Zero();
          Vec3L bt = Vec3L::Zero();
          for (int i = 0; i < n; ++i) {
            if (!(wt(i) > 0)) continue;
            const Vec3L u = unit_l(i);
            const Mat3L Q = Mat3L::Identity() - u * u.transpose();
            A += wt(i) * Q;
            bt += wt(i) * Q * (s.C.col(i).cast<LD>() - RL * s.X.col(i).cast<LD>());
          }
          const Vec3L t_ref = A.inverse() * bt;
          auto eq1 = [&](const Vec3L& t, int* front) {
            LD e = 0;
            *front = 0;
            for (int i = 0; i < n; ++i) {
              const Vec3L x = RL * s.X.col(i).cast<LD>() + t - s.C.col(i).cast<LD>();
              const Vec3L u = unit_l(i);
              const LD d = u.dot(x);
              *front += d > 0;
              if (wt(i) > 0) e += wt(i) * (x - u * d).squaredNorm();
            }
            return e;
          };
          int front_ref = 0;
          const LD e_min = eq1(t_ref, &front_ref);
          const Eigen::Vector3d t = gc.translation(R);
          const double t_err = static_cast<double>((t.cast<LD>() - t_ref).norm() / (1 + t_ref.norm()));
          const double q_err = static_cast<double>(
              std::abs(static_cast<LD>(gc.cost.quartic.value(q) * gc.cost.to_input_units()) - e_min) / e_min);
          int front_at_t = 0;
          const LD e_ref = eq1(t.cast<LD>(), &front_at_t);
          int front = -1;
          const double e = detail::generalized_eq1_cost(gc, R, t, s.X, s.U, s.C, w, &front);
          const double e_err = static_cast<double>(std::abs(static_cast<LD>(e) - e_ref) / e_ref);
          worst_t = std::max(worst_t, t_err);
          worst_q = std::max(worst_q, q_err);
          worst_e = std::max(worst_e, e_err);
          CHECK(t_err <= 1e-10, "n=%d w=%d copy %d: translation err %.3e", n, weighted, limit, t_err);
          // The quartic comes from sums in normalised units, and one point is 1e3 away: agreement
          // to ~1e6 ulps of its sums. GCC builds give 3e-11 here, Clang's (the wheels') 1.8e-9 at
          // n = 3 (every copy: outside the kernels); rank_stage's model_error guards the solves.
          CHECK(q_err <= 1e-8, "n=%d w=%d copy %d: quartic vs Eq. (1) err %.3e", n, weighted, limit, q_err);
          CHECK(e_err <= 1e-12, "n=%d w=%d copy %d: Eq. (1) err %.3e", n, weighted, limit, e_err);
          CHECK(front == front_at_t, "n=%d w=%d copy %d: in front %d vs %d", n, weighted, limit, front,
                front_at_t);
          ++checked;
          // Strided columns (the top rows of 4 x n matrices): the same bits as packed.
          if (k == 0) {
            Eigen::Matrix4Xd X4(4, n), U4(4, n), C4(4, n);
            X4.topRows<3>() = s.X;
            U4.topRows<3>() = s.U;
            C4.topRows<3>() = s.C;
            X4.row(3).setConstant(std::nan(""));
            U4.row(3).setConstant(std::nan(""));
            C4.row(3).setConstant(std::nan(""));
            const auto gs =
                detail::build_generalized_cost(X4.topRows<3>(), U4.topRows<3>(), C4.topRows<3>(), w);
            int fs = -1;
            const double es = detail::generalized_eq1_cost(gs, R, t, X4.topRows<3>(), U4.topRows<3>(),
                                                           C4.topRows<3>(), w, &fs);
            CHECK(gs.t0 == gc.t0 && gs.b == gc.b && gs.k == gc.k && gs.cost.quartic.G == gc.cost.quartic.G &&
                      es == e && fs == front,
                  "n=%d w=%d copy %d: strided columns differ from packed", n, weighted, limit);
          }
        }
        // A zero-weight point adds nothing to the rig's sums, whatever its (finite) origin: the
        // same bits.
        if (weighted) {
          Eigen::Matrix3Xd C = s.C;
          C.col(1) = Eigen::Vector3d(1e150, -1e150, 3e149);
          const auto gz = detail::build_generalized_cost(s.X, s.U, C, w);
          CHECK(w[1] == 0 && gz.origins_checked && gz.t0 == gc.t0 && gz.b == gc.b && gz.k == gc.k &&
                    gz.cost.quartic.G == gc.cost.quartic.G,
                "n=%d copy %d: a zero-weight point's origin changed the cost", n, limit);
        }
        // A non-finite origin (zero weight or not) is seen by the pass.
        for (int i : {0, n / 2, n - 1}) {
          Eigen::Matrix3Xd C = s.C;
          C(i % 3, i) = i % 2 ? std::numeric_limits<double>::infinity() : std::nan("");
          CHECK(!detail::build_generalized_cost(s.X, s.U, C, w).origins_checked,
                "n=%d w=%d copy %d: bad origin %d not seen", n, weighted, limit, i);
        }
      }
  }
  detail::set_simd_limit(2);
  std::printf(
      "kernel copies (AVX-512, AVX2, baseline where the CPU has them) vs long double: %d checks, worst "
      "translation %.2e, quartic %.2e, Eq. (1) %.2e\n",
      checked, worst_t, worst_q, worst_e);
}

void test_central_equivalence() {
  std::mt19937 rng(3);
  int agree = 0, total = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 4 + trial % 20;
    const sospnp_test::Instance in = sospnp_test::make_instance(rng, n, 1.0 + trial % 5, trial % 4 == 0);
    // Rays from one centre c: x_rig = x_cam + c (the rig frame is the camera frame shifted).
    const Eigen::Vector3d c = trial % 2 ? Eigen::Vector3d::Zero() : Eigen::Vector3d(0.3, -0.2, 0.7);
    const Eigen::Matrix3Xd C = c.replicate(1, n);
    const PnPResult a = solve_pnp(in.X, in.U);
    const PnPResult b = solve_generalized_pnp(in.X, in.U, C, Eigen::VectorXd());
    ++total;
    const bool same = a.status == b.status && a.certified == b.certified && (a.R - b.R).norm() < 1e-12 &&
                      (a.t + c - b.t).norm() < 1e-12 * (1 + a.t.norm()) &&
                      std::abs(a.cost - b.cost) <= 1e-12 * (a.cost + a.cost_scale) &&
                      std::abs(a.lower_bound - b.lower_bound) <= 1e-12 * (a.cost + a.cost_scale);
    if (!same)
      std::printf("central mismatch n=%d: status %s/%s cost %.6g/%.6g lb %.6g/%.6g\n", n,
                  status_name(a.status), status_name(b.status), a.cost, b.cost, a.lower_bound, b.lower_bound);
    agree += same;
  }
  CHECK(agree == total, "solve_generalized_pnp = solve_pnp with coincident origins: %d/%d", agree, total);
}

void test_degenerate() {
  std::mt19937 rng(4);
  RigScene s = make_rig(rng, 10, 1.0, 0.0);
  {
    Eigen::Matrix3Xd U = s.U.col(0).replicate(1, 10);  // all rays parallel
    const PnPResult r = solve_generalized_pnp(s.X, U, s.C, Eigen::VectorXd());
    CHECK(r.status == Status::kDegenerate, "parallel rays: %s", status_name(r.status));
  }
  {
    Eigen::Matrix3Xd X(3, 10);  // all points on one ray (a line)
    for (int i = 0; i < 10; ++i) X.col(i) = s.X.col(0) + (0.5 * i) * Eigen::Vector3d(0.2, 0.3, 1.0);
    const PnPResult r = solve_generalized_pnp(X, s.U, s.C, Eigen::VectorXd());
    CHECK(r.status == Status::kDegenerate, "collinear points: %s", status_name(r.status));
  }
  bool thrown = false;
  try {
    solve_generalized_pnp(s.X.leftCols(2), s.U.leftCols(2), s.C.leftCols(2), Eigen::VectorXd());
  } catch (const InvalidInput&) { thrown = true; }
  CHECK(thrown, "fewer than 3 rays must throw");
  thrown = false;
  try {
    solve_generalized_pnp(s.X, s.U, s.C.leftCols(9), Eigen::VectorXd());
  } catch (const InvalidInput& e) { thrown = std::string(e.what()).rfind("origins", 0) == 0; }
  CHECK(thrown, "wrong origins count: InvalidInput naming origins");
  Eigen::Matrix3Xd Cbad = s.C;
  Cbad(0, 3) = std::nan("");
  thrown = false;
  try {
    solve_generalized_pnp(s.X, s.U, Cbad, Eigen::VectorXd());
  } catch (const InvalidInput&) { thrown = true; }
  CHECK(thrown, "NaN origin must throw");
}

void test_random_rigs(int count) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u01(0, 1);
  int certified = 0, reached = 0, bound_ok = 0, total = 0, in_front = 0, in_front_ok = 0;
  double worst_excess = 0, worst_bound = -1e300;
  for (int trial = 0; trial < count; ++trial) {
    const int n = 10 + static_cast<int>(u01(rng) * 41) % 41;
    const double noise = 10.0 * u01(rng);
    const double share = trial % 4 == 0 ? 0.2 + 0.3 * u01(rng) : 0.0;
    const RigScene s = make_rig(rng, n, noise, share);
    const PnPResult r = solve_generalized_pnp(s.X, s.U, s.C, Eigen::VectorXd());
    const Oracle o(s);
    const double fmin = std::min(o.many_start_min(rng, 12, &s.R), o.local_min(r.R));
    ++total;
    certified += r.certified;
    const double tol = 1e-6 * fmin + 1e-9 * r.cost_scale;
    // The global minimum behind the cameras (random rays): the certificate, if any, is over the
    // poses with every point in front (Certificate::kInFront), above the unconstrained minimum;
    // not proven: kBehindCamera, or kDepthNearZero when the best pose in front has a depth ~0.
    if (r.certificate == Certificate::kInFront || r.status == Status::kBehindCamera ||
        r.status == Status::kDepthNearZero) {
      ++in_front;
      if (!r.certified)
        std::printf("rig %d: global minimum behind, status %s, certificate %s, lb %.9g cost %.9g min %.9g\n",
                    trial, status_name(r.status), certificate_name(r.certificate), r.lower_bound, r.cost,
                    fmin);
      in_front_ok += r.cost >= fmin - tol && r.lower_bound <= r.cost + tol;
      reached += 1;
      bound_ok += 1;
      continue;
    }
    const double excess = (r.upper_bound - fmin) / std::max(fmin, 1e-300);
    worst_excess = std::max(worst_excess, excess);
    reached += r.upper_bound <= fmin + tol && r.cost <= fmin + tol;
    const double above = (r.lower_bound - fmin) / (fmin + 1e-12 * r.cost_scale);
    worst_bound = std::max(worst_bound, above);
    bound_ok += !(r.lower_bound > fmin + 1e-9 * fmin + 1e-12 * r.cost_scale);
    if (!r.certified || !(r.cost <= fmin + tol))
      std::printf("rig %d: n=%d noise=%.1f random=%d status=%s cost=%.9g min=%.9g lb=%.9g\n", trial, n, noise,
                  s.n_random, status_name(r.status), r.cost, fmin, r.lower_bound);
  }
  std::printf(
      "random rigs: %d, certified %d (%.2f%%), global minimum reached %d, bound <= minimum %d; "
      "worst (found - min)/min %.2e, worst (bound - min)/min %.2e\n",
      total, certified, 100.0 * certified / total, reached, bound_ok, worst_excess, worst_bound);
  std::printf(
      "  of which %d with the global minimum behind the cameras (in-front proof or behind_camera), "
      "consistent %d\n",
      in_front, in_front_ok);
  CHECK(in_front_ok == in_front, "in-front results consistent: %d/%d", in_front_ok, in_front);
  CHECK(reached == total, "global minimum reached on every rig: %d/%d", reached, total);
  CHECK(bound_ok == total, "bound never above the minimum: %d/%d", bound_ok, total);
  CHECK(certified >= total * 98 / 100, "certified share >= 98%%: %d/%d", certified, total);
}

void test_ransac_and_refine() {
  std::mt19937 rng(6);
  int good = 0, total = 0;
  for (int trial = 0; trial < 20; ++trial) {
    RigScene s = make_rig(rng, 60, 1.0, 0.0, 3);
    // Pixels in each camera; 30% outliers.
    Rig rig;
    for (const Pose& p : s.cam_from_rig) {
      rig.cameras.push_back(Camera::make("pinhole", 800, 800, 0, 0));
      rig.cam_from_rig.push_back(p);
    }
    Eigen::Matrix2Xd px(2, 60);
    Eigen::VectorXi cam(60);
    std::vector<int> outlier(60, 0);
    for (int i = 0; i < 60; ++i) {
      const Pose& p = s.cam_from_rig[s.cam[i]];
      const Eigen::Vector3d uc = p.R * s.U.col(i);
      px.col(i) = Eigen::Vector2d(800 * uc.x() / uc.z(), 800 * uc.y() / uc.z());
      cam[i] = s.cam[i];
      if (i % 10 < 3) {
        px.col(i) += Eigen::Vector2d(50 + 100 * (i % 7), -80 + 30 * (i % 5));
        outlier[i] = 1;
      }
    }
    RansacOptions opt;
    opt.seed = trial;
    opt.refine_lm = true;
    const RansacResult r = estimate_generalized_pose_ransac(s.X, px, cam, rig, opt);
    int wrong = 0;
    for (int i = 0; i < 60; ++i) wrong += (r.inliers[i] != 0) == (outlier[i] != 0);
    ++total;
    const double rot_err = Eigen::AngleAxisd(r.R * s.R.transpose()).angle() * 180 / M_PI;
    good += r.success && wrong <= 2 && rot_err < 0.5 && r.certificate.certified;
  }
  CHECK(good == total, "generalized RANSAC: inliers and pose on %d/%d rigs", good, total);
}

}  // namespace

int main(int argc, char** argv) {
  const int rigs = argc > 1 ? std::stoi(argv[1]) : 1000;
  test_gp3p();
  test_cost_model();
  test_kernel_copies();
  test_central_equivalence();
  test_degenerate();
  test_random_rigs(rigs);
  test_ransac_and_refine();
  return sospnp_test::report();
}
