#include "sos/lasserre.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <array>
#include <cmath>
#include <vector>

#include "linalg/symmetric_eigen.h"

namespace sospnp::detail {

namespace {

constexpr int kZ = 15;     // z = (1, q_0..q_3, v_0..v_9)
constexpr int kMono = 70;  // monomials of degree <= 4 in 4 variables
constexpr int kVars = 66;  // gamma, lambda (15), kappa (50)
constexpr int kE = 5;      // max upper-triangle entries of one A_i
using Problem = SdpProblem<kZ, kVars, kE>;
using Vec15 = Eigen::Matrix<double, 15, 1>;
using VecY = Eigen::Matrix<double, kVars, 1>;

// Monomial bookkeeping for degree <= 4.
struct Monomials {
  std::array<std::array<int, 4>, kMono> exps{};
  std::array<int, 625> index{};                   // base-5 code of the exponents -> index
  std::array<std::array<int, 4>, kZ> zexp{};      // exponents of z_i
  std::array<std::array<int, kZ>, kZ> product{};  // z_i z_j = monomial product[i][j]
  std::array<int, 35> quartic{};                  // Basis4 quartic index -> monomial index
  std::array<std::array<int, 4>, kZ> times_sq{};  // z_m q_c^2 -> monomial index
  static int code(const std::array<int, 4>& e) { return ((e[0] * 5 + e[1]) * 5 + e[2]) * 5 + e[3]; }
  int of(const std::array<int, 4>& e) const { return index[code(e)]; }

  Monomials() {
    index.fill(-1);
    int k = 0;
    for (int d = 0; d <= 4; ++d)
      for (int a = d; a >= 0; --a)
        for (int b = d - a; b >= 0; --b)
          for (int c = d - a - b; c >= 0; --c) {
            exps[k] = {a, b, c, d - a - b - c};
            index[code(exps[k])] = k;
            ++k;
          }
    const Basis4& B = Basis4::get();
    zexp[0] = {0, 0, 0, 0};
    for (int a = 0; a < 4; ++a) {
      zexp[1 + a] = {0, 0, 0, 0};
      zexp[1 + a][a] = 1;
    }
    for (int i = 0; i < 10; ++i) {
      zexp[5 + i] = {0, 0, 0, 0};
      zexp[5 + i][B.quad[i][0]]++;
      zexp[5 + i][B.quad[i][1]]++;
    }
    for (int i = 0; i < kZ; ++i)
      for (int j = 0; j < kZ; ++j) {
        std::array<int, 4> e;
        for (int a = 0; a < 4; ++a) e[a] = zexp[i][a] + zexp[j][a];
        product[i][j] = of(e);
      }
    for (int a = 0; a < 35; ++a) quartic[a] = of(B.exps[a]);
    for (int m = 0; m < kZ; ++m)
      for (int c = 0; c < 4; ++c) {
        std::array<int, 4> e = zexp[m];
        e[c] += 2;
        times_sq[m][c] = of(e);
      }
  }
  static const Monomials& get() {
    static const Monomials m;
    return m;
  }
};

struct Template {
  Problem p;
  VecY y0;   // strictly feasible dual start (data independent: S(y0) - C is fixed)
  Mat15 X0;  // positive definite primal start
  // For each monomial, one upper entry (i <= j) representing it and its weight (1 diagonal,
  // 2 off-diagonal): the entry that carries a multiplier's terms.
  std::array<std::array<int, 2>, kMono> rep{};
};

// Uniform-S^3 moment E[q^e] for |e| <= 4.
double sphere_moment(const std::array<int, 4>& e) {
  int deg = 0, twos = 0, fours = 0;
  for (int a = 0; a < 4; ++a) {
    if (e[a] % 2) return 0.0;
    deg += e[a];
    twos += e[a] == 2;
    fours += e[a] == 4;
  }
  if (deg == 0) return 1.0;
  if (deg == 2) return 0.25;
  return fours ? 1.0 / 8.0 : 1.0 / 24.0;  // deg 4: q_a^4 or q_a^2 q_b^2
}

const Template& get_template() {
  static const Template t = [] {
    const Monomials& mo = Monomials::get();
    const Basis4& B4 = Basis4::get();
    Template t;
    // entries of each monomial
    std::array<std::vector<std::array<int, 2>>, kMono> entries;
    for (int i = 0; i < kZ; ++i)
      for (int j = i; j < kZ; ++j) entries[mo.product[i][j]].push_back({i, j});
    for (int a = 0; a < kMono; ++a) {
      // prefer a diagonal representative (better scaled), else the first
      t.rep[a] = entries[a].front();
      for (const auto& e : entries[a])
        if (e[0] == e[1]) {
          t.rep[a] = e;
          break;
        }
    }
    auto add_monomial = [&](SparseSym<kE>& s, int a, double coef) {
      const auto& e = t.rep[a];
      s.add(e[0], e[1], e[0] == e[1] ? coef : 0.5 * coef);
    };
    Problem& p = t.p;
    p.C.setZero();
    p.b.setZero();
    p.b[0] = 1.0;
    p.A[0].add(0, 0, 1.0);          // gamma * 1
    for (int m = 0; m < kZ; ++m) {  // lambda_m: z^T A z = m (|q|^2 - 1)
      SparseSym<kE>& s = p.A[1 + m];
      for (int c = 0; c < 4; ++c) add_monomial(s, mo.times_sq[m][c], 1.0);
      add_monomial(s, mo.product[0][m], -1.0);
    }
    int k = 1 + kZ;
    for (int a = 0; a < kMono; ++a) {  // kernel: differences of two entries of one monomial
      const auto& es = entries[a];
      for (size_t r = 1; r < es.size(); ++r) {
        SparseSym<kE>& s = p.A[k++];
        const auto& e0 = es[0];
        const auto& e1 = es[r];
        s.add(e0[0], e0[1], e0[0] == e0[1] ? 1.0 : 0.5);
        s.add(e1[0], e1[1], e1[0] == e1[1] ? -1.0 : -0.5);
      }
    }
    if (k != kVars) std::abort();  // 1 + 15 + 50
    // Dual start: S(y0) = blockdiag(1/2, I/4, G0 + H/4) with gamma = -1, i.e.
    // sum_i y0_i A_i = C - S(y0) = -blockdiag(1/2, I/4, H/4) (C = blockdiag(0, 0, G0)).
    Mat15 target = Mat15::Zero();
    target(0, 0) = -0.5;
    for (int a = 0; a < 4; ++a) target(1 + a, 1 + a) = -0.25;
    target.block<10, 10>(5, 5) = -0.25 * B4.H;
    Eigen::Matrix<double, 120, kVars> Amat;
    Eigen::Matrix<double, 120, 1> rhs;
    for (int i = 0; i < kVars; ++i) {
      const Mat15 d = p.A[i].dense<15>();
      int r = 0;
      for (int c = 0; c < kZ; ++c)
        for (int rr = c; rr < kZ; ++rr) Amat(r++, i) = d(rr, c);
    }
    {
      int r = 0;
      for (int c = 0; c < kZ; ++c)
        for (int rr = c; rr < kZ; ++rr) rhs[r++] = target(rr, c);
    }
    t.y0 = Amat.colPivHouseholderQr().solve(rhs);
    t.y0[0] = -1.0;  // exact in exact arithmetic; the solve recomputes S from y anyway
    // Primal start: moments of the mixture of two spheres |q|^2 = 1 -/+ delta (weights 1/2):
    // L(1) = 1 and L(|q|^2) = 1 hold, the rest of the sphere constraints only nearly; it is
    // positive definite (no nonzero polynomial of degree <= 2 vanishes on two spheres).
    const double delta = 0.5;
    for (int i = 0; i < kZ; ++i)
      for (int j = 0; j < kZ; ++j) {
        const auto& e = mo.exps[mo.product[i][j]];
        const int deg = e[0] + e[1] + e[2] + e[3];
        const double radial = deg == 4 ? 1.0 + delta * delta : 1.0;  // E[r^deg]
        t.X0(i, j) = radial * sphere_moment(e);
      }
    return t;
  }();
  return t;
}

// Early stop, as in relaxation.cc: candidates from the degree-4 moments once <X, S> is small,
// stop when the rigorous bound certifies the best polished one.
struct LasserreStop {
  const Quartic4& p4;
  const CertifyTarget& target;
  Minima& minima;
  bool operator()(const SdpSolution<kZ, kVars>& s) {
    const double xs = s.X.cwiseProduct(s.S).sum();
    if (xs > 1e-5) return false;
    if (minima.count == 0) {
      const Candidates c = candidate_minimisers(s.X.block<10, 10>(5, 5));
      for (int k = 0; k < c.count; ++k) minima.add_polished(p4, c.q[k]);
    }
    const double fhat = minima.best();
    const double gamma = s.y[0];
    const double tol = target.abs_tolerance + target.rel_tolerance * fhat;
    if (fhat - gamma > tol) return false;
    const Vec15 lam = s.y.segment<kZ>(1);
    return fhat - lasserre_lower_bound(p4, gamma, s.S, lam) <= tol;
  }
};

}  // namespace

double lasserre_lower_bound(const Quartic4& p4, double gamma, const Mat15& B, const Vec15& multiplier) {
  const Monomials& mo = Monomials::get();
  Eigen::Matrix<double, kMono, 1> e = Eigen::Matrix<double, kMono, 1>::Zero();
  const auto c4 = p4.coefficients();
  for (int a = 0; a < 35; ++a) e[mo.quartic[a]] += c4[a];
  e[0] -= gamma;
  for (int i = 0; i < kZ; ++i)
    for (int j = 0; j < kZ; ++j) e[mo.product[i][j]] -= B(i, j);
  for (int m = 0; m < kZ; ++m) {
    for (int c = 0; c < 4; ++c) e[mo.times_sq[m][c]] -= multiplier[m];
    e[mo.product[0][m]] += multiplier[m];
  }
  const double margin = 1e-13 * B.norm();
  double lmin_term = 0.0;
  Eigen::LLT<Mat15> ch(B - margin * Mat15::Identity());
  if (ch.info() != Eigen::Success) {
    lmin_term = 3.0 * std::min(0.0, symmetric_eigenvalues<15>(B)[0] - margin);
  }
  return gamma + lmin_term - e.cwiseAbs().sum();
}

LasserreOutput solve_lasserre(const Quartic4& p4, const SdpOptions& options, const CertifyTarget* target) {
  const Template& t = get_template();
  Problem prob = t.p;
  prob.C.setZero();
  prob.C.block<10, 10>(5, 5) = p4.G;
  SdpSolver<kZ, kVars, kE> solver(prob);
  LasserreOutput out;
  SdpSolution<kZ, kVars> sol;
  if (target) {
    sol = solver.solve(t.X0, t.y0, options, LasserreStop{p4, *target, out.minima});
  } else {
    sol = solver.solve(t.X0, t.y0, options);
  }
  out.gamma = sol.y[0];
  out.gram = sol.S;
  out.moments = sol.X;
  out.moments10 = sol.X.block<10, 10>(5, 5);
  out.multiplier = sol.y.segment<kZ>(1);
  out.iterations = sol.iterations;
  out.status = sol.status;
  out.stopped_early = sol.stopped_early;
  out.lower_bound = lasserre_lower_bound(p4, out.gamma, out.gram, out.multiplier);
  return out;
}

RelaxationOutput to_relaxation_output(const LasserreOutput& l) {
  RelaxationOutput r;
  r.gamma = l.gamma;
  r.lower_bound = l.lower_bound;
  r.moments = l.moments10;
  r.gram.setZero();
  r.iterations = l.iterations;
  r.status = l.status;
  r.stopped_early = l.stopped_early;
  r.minima = l.minima;
  return r;
}

}  // namespace sospnp::detail
