// The localized SOS bound of localized.h, solved by a primal-dual interior-point method that
// works block by block. Same method as sdp.h (HKM direction, Mehrotra predictor-corrector;
// Helmberg-Rendl-Vanderbei-Wolkowicz 1996, Mehrotra 1992) on the dual (image) form
//
//   Z(y) = C - sum_i y_i A_i = blockdiag(B, S_1, .., S_K)  PSD,   max y_0 (= gamma),
//
// but every N x N operation of sdp.h (Cholesky, inverse, products, step to the cone's edge) is
// done on the diagonal blocks only (one 10 x 10, or 13 x 13 with the translation free, and K
// 4 x 4): C, every A_i and the starts are block diagonal, so the iterates are, exactly. The
// Schur complement H_ij = sum over blocks of tr(A_i X A_j Z^-1) is assembled block by block and
// factored densely (21 + 10K rows). K is a run-time value (1..kMaxK): one compiled solver for
// every number of constraints, fixed-size storage (no heap allocation).
//
// Shared with sdp.h's SdpSolver: the per-block linear algebra (linalg/small_dense.h: Cholesky,
// L^-1, Z^-1, the step to the PSD cone's edge), the stopping rules (IpmStopRule), the breakdown
// status (ipm_breakdown) and Mehrotra's centring (mehrotra_sigma). What differs, because the
// cone is block diagonal and K is known only at run time: the iterates (Blocks: one dense
// block and K 4 x 4 ones, where SdpSolver keeps full N x N matrices of compile-time size), the
// structured Schur assembly, the run-time-size Schur factor (schur_cholesky, four columns at a
// time), and the diagonal shift on a rank-deficient Schur matrix (scaled by the diagonal's
// maximum before any shift, where SdpSolver rescales after each): sharing those would change
// the results' last bits.
// Assumes what localized.h assumes (p4's Gram matrix PSD, O(1); C_j symmetric, O(1)).
#include "sos/localized.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "linalg/small_dense.h"
#include "linalg/symmetric_eigen.h"
#include "simd/dispatch.h"

namespace sospnp::detail {

namespace {

using Mat10 = Eigen::Matrix<double, 10, 10>;
using Mat4 = Eigen::Matrix4d;
constexpr int kMaxK = kLocalizedMaxConstraints;
constexpr int kMaxM = 21 + 10 * kMaxK;
// full (both triangles) entries of one A_i in the first block: 19 in the 10 x 10 part, 6 in the
// translation's rows and columns
constexpr int kMaxE = 26;

// NB = 10, or 13 with the translation free (the Gram block of [v(q); s]).
template <int NB>
struct Blocks {
  Eigen::Matrix<double, NB, NB> b;
  std::array<Mat4, kMaxK> s;
};

using MatMM = Eigen::Matrix<double, kMaxM, kMaxM>;

// Dense Cholesky of the leading m x m block (lower triangle read): four columns at a time,
// their update from the finished columns in 4 x 4 register tiles (rows padded to kRows, zero).
constexpr int kRows = (kMaxM + 3) / 4 * 4;
struct SchurFactor {
  Eigen::Matrix<double, kRows, kMaxM> L =
      Eigen::Matrix<double, kRows, kMaxM>::Zero();  // lower, diagonal included
  std::array<double, kMaxM> dinv;
};

// The Schur complement, its factor and solves, compiled for AVX2 too where the dispatcher allows
// (SOSPNP_SIMD_X86, simd/dispatch.h; chosen at run
// time). Without FMA (not enabled by "avx2") and with no reassociation, both copies compute the
// same operations in the same order: the same bits on every x86-64 machine. GCC only: Clang's
// target_clones leaves the inline Eigen functions the clones call undefined at link time.
#if defined(SOSPNP_SIMD_X86) && !defined(__clang__)
#define SOSPNP_SCHUR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SOSPNP_SCHUR_CLONES
#endif

SOSPNP_SCHUR_CLONES bool schur_cholesky(const MatMM& A, int m, SchurFactor& f) {
  for (int j0 = 0; j0 < m; j0 += 4) {
    const int nb = std::min(4, m - j0);
    double lr[4][kMaxM];  // lr[b][k] = L(j0 + b, k), k < j0 (zero for b >= nb)
    for (int b = 0; b < 4; ++b)
      for (int k = 0; k < j0; ++k) lr[b][k] = b < nb ? f.L(j0 + b, k) : 0.0;
    double c[4][kRows];
    for (int i = j0; i < m; i += 4) {
      double acc[4][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}};
      for (int k = 0; k < j0; ++k) {
        const double* lk = &f.L.coeff(i, k);
        for (int b = 0; b < 4; ++b)
          for (int r = 0; r < 4; ++r) acc[b][r] += lr[b][k] * lk[r];
      }
      const int nr = std::min(4, m - i);
      for (int b = 0; b < nb; ++b)
        for (int r = 0; r < nr; ++r) c[b][i + r] = A(i + r, j0 + b) - acc[b][r];
    }
    for (int b = 0; b < nb; ++b) {
      const int j = j0 + b;
      for (int p = 0; p < b; ++p) {
        const double ljp = f.L(j, j0 + p);
        const double* lp = &f.L.coeff(0, j0 + p);
        for (int i = j; i < m; ++i) c[b][i] -= ljp * lp[i];
      }
      const double djj = c[b][j];
      if (!(djj > 0) || !std::isfinite(djj)) return false;
      const double ljj = std::sqrt(djj), inv = 1.0 / ljj;
      f.dinv[j] = inv;
      double* lj = &f.L.coeffRef(0, j);
      lj[j] = ljj;
      for (int i = j + 1; i < m; ++i) lj[i] = c[b][i] * inv;
    }
  }
  return true;
}

SOSPNP_SCHUR_CLONES void schur_solve(const SchurFactor& f, int m, const double* b, double* x) {
  double r[kMaxM];
  for (int i = 0; i < m; ++i) r[i] = b[i];
  for (int k = 0; k < m; ++k) {  // L z = b
    const double t = r[k] * f.dinv[k];
    r[k] = t;
    const double* lk = &f.L.coeff(0, k);
    for (int i = k + 1; i < m; ++i) r[i] -= t * lk[i];
  }
  for (int k = m - 1; k >= 0; --k) {  // L^T x = z (four partial sums: no latency chain)
    const double* lk = &f.L.coeff(0, k);
    double s4[4] = {0, 0, 0, 0};
    int i = k + 1;
    for (; i + 4 <= m; i += 4)
      for (int l = 0; l < 4; ++l) s4[l] += lk[i + l] * x[i + l];
    for (int l = 0; i < m; ++i, ++l) s4[l] += lk[i] * x[i];
    x[k] = (r[k] - ((s4[0] + s4[1]) + (s4[2] + s4[3]))) * f.dinv[k];
  }
}

// One block's factor data: Cholesky of Z, L^-1, Z^-1.
template <int N>
struct BlockChol {
  small::Chol<N> f;
  small::Mat<N> Li, inv;
};

template <int NB>
class BlockSdp {
 public:
  using MatB = Eigen::Matrix<double, NB, NB>;
  using VecB = Eigen::Matrix<double, NB, 1>;
  using Blk = Blocks<NB>;
  // ft, b: the translation block (NB = 13 only; b[j] the translation coefficients of C_j).
  BlockSdp(const Quartic4& p4, const Eigen::Matrix4d* C, int K, const FreeTranslation* ft,
           const Eigen::Vector3d* b)
      : p4_(p4), K_(K), m_(21 + 10 * K), ft_(ft) {
    static_assert(NB == 10 || NB == 13, "BlockSdp: 10 or 13");
    const Basis4& basis = Basis4::get();
    C0_.setZero();
    C0_.template topLeftCorner<10, 10>() = p4.G;
    if constexpr (NB == 13) C0_.template bottomRightCorner<3, 3>() = ft->M;
    // gamma: the diagonal of |q|^4's Gram matrix (as sdp.h's localized problem did)
    for (int i = 0; i < 10; ++i) push(0, i, i, basis.H(i, i));
    for (int k = 0; k < basis.kKernel; ++k) {
      const auto& nk = basis.kernel[k];
      for (int e = 0; e < nk.count; ++e) push(k + 1, nk.row[e], nk.col[e], -nk.val[e]);
    }
    for (int j = 0; j < K; ++j) {
      C_[j] = C[j];
      const Eigen::Matrix<double, 10, 1> mvec = form_on_quadratics(C[j]);
      // (m_j; -b_j): A_(j, t) = (c_t / 2)(e_t m^T + m e_t^T) on the whole first block, so that
      // its translation entries are the -(c_t / 2) b_j of G / 2 = sum_j b_j s_j^T / 2.
      mv_[j].setZero();
      mv_[j].template head<10>() = mvec;
      if constexpr (NB == 13) {
        b_[j] = b[j];
        mv_[j].template tail<3>() = -b[j];
      }
      cmax_[j] = symmetric_eigenvalues<4>(C[j])[3];
      for (int t = 0; t < 10; ++t) {
        const int a = basis.quad[t][0], b = basis.quad[t][1];
        const int i = 21 + 10 * j + t;
        // q^T S q with S_ab = S_ba = y: (a == b ? 1 : 2) y v_t; its product with m^T v has
        // the Gram matrix (coef / 2)(e_t m^T + m e_t^T).
        const double coef = a == b ? 1.0 : 2.0;
        ct_[t] = coef;
        SparseSym<10> up;
        for (int c = 0; c < 10; ++c)
          if (mvec[c] != 0) up.add(t, c, c == t ? coef * mvec[c] : 0.5 * coef * mvec[c]);
        for (int e = 0; e < up.count; ++e) push(i, up.row[e], up.col[e], up.val[e]);
        if constexpr (NB == 13)
          for (int a3 = 0; a3 < 3; ++a3)
            if (b_[j][a3] != 0) push(i, t, 10 + a3, -0.5 * coef * b_[j][a3]);
        sa_[j][t] = static_cast<unsigned char>(a);
        sb_[j][t] = static_cast<unsigned char>(b);
      }
    }
  }

  double bound_of(const Blk& Z, double gamma) const {
    if constexpr (NB == 13) {
      const Mat10 H = Z.b.template topLeftCorner<10, 10>();
      return localized_lower_bound_free(p4_, C_.data(), cmax_.data(), b_.data(), K_, gamma, H, Z.s.data(),
                                        *ft_);
    } else {
      return localized_lower_bound(p4_, C_.data(), cmax_.data(), K_, gamma, Z.b, Z.s.data());
    }
  }

  LocalizedOutput solve(const SdpOptions& opt, double stop_at) const;

 private:
  // The solver's state: iterates, their block factors, the Schur matrix (on the stack).
  struct Work {
    std::array<double, kMaxM> y{}, dy{}, rhs{}, t1{}, t2{};
    Blk Z, X, Zinv, dX, dZ, P, W;
    BlockChol<NB> zb, xb;
    std::array<BlockChol<4>, kMaxK> zs, xs4;
    MatMM H;
    SchurFactor Lm;
    double best = -std::numeric_limits<double>::infinity();  // best rigorous bound met
  };
  void start(Work& w) const;
  bool factor_z(Work& w) const;
  bool factor(Work& w) const;
  double step(const Work& w, bool primal, const Blk& D, double cap) const;
  void mehrotra_step(Work& w, double mu, const SdpOptions& opt, double& alpha_p, double& alpha_d) const;
  bool take_step(Work& w, double alpha_p, double alpha_d) const;
  LocalizedOutput finish(const Work& w, SdpStatus st, int it, bool stopped_early = false) const;

  // A_i's entry (r, c) = (c, r) = v of the 10 x 10 block (r <= c given once).
  void push(int i, int r, int c, double v) {
    int& n = ne_[i];
    fr_[i][n] = static_cast<unsigned char>(r);
    fc_[i][n] = static_cast<unsigned char>(c);
    fv_[i][n++] = v;
    if (r != c) {
      fr_[i][n] = static_cast<unsigned char>(c);
      fc_[i][n] = static_cast<unsigned char>(r);
      fv_[i][n++] = v;
    }
  }
  void dual_slack(const double* y, Blk& Z) const {
    Z.b = C0_;
    for (int i = 0; i < m_; ++i)
      for (int e = 0; e < ne_[i]; ++e) Z.b(fr_[i][e], fc_[i][e]) -= y[i] * fv_[i][e];
    for (int j = 0; j < K_; ++j)
      for (int t = 0; t < 10; ++t) {  // A_i's block j entry is -1 at (a, b) and (b, a)
        const double v = y[21 + 10 * j + t];
        Z.s[j](sa_[j][t], sb_[j][t]) = v;
        Z.s[j](sb_[j][t], sa_[j][t]) = v;
      }
  }
  // r_i = <A_i, Y> (Y need not be symmetric).
  void apply(const Blk& Y, double* r) const {
    for (int i = 0; i < m_; ++i) {
      double acc = 0;
      for (int e = 0; e < ne_[i]; ++e) acc += fv_[i][e] * Y.b(fr_[i][e], fc_[i][e]);
      r[i] = acc;
    }
    for (int j = 0; j < K_; ++j)
      for (int t = 0; t < 10; ++t) {
        const int a = sa_[j][t], b = sb_[j][t];
        r[21 + 10 * j + t] -= a == b ? Y.s[j](a, a) : Y.s[j](a, b) + Y.s[j](b, a);
      }
  }
  // dZ = -sum_i dy_i A_i.
  void combine(const double* dy, Blk& dZ) const {
    dZ.b.setZero();
    for (int i = 0; i < m_; ++i)
      for (int e = 0; e < ne_[i]; ++e) dZ.b(fr_[i][e], fc_[i][e]) -= dy[i] * fv_[i][e];
    for (int j = 0; j < K_; ++j)
      for (int t = 0; t < 10; ++t) {
        const double v = dy[21 + 10 * j + t];
        dZ.s[j](sa_[j][t], sb_[j][t]) = v;
        dZ.s[j](sb_[j][t], sa_[j][t]) = v;
      }
  }
  SOSPNP_SCHUR_CLONES void assemble_schur(const Blk& X, const Blk& Zinv, MatMM& H) const;
  void direction(const Blk& X, const Blk& Zinv, const SchurFactor& Lm, const double* rhs, const Blk* W,
                 Blk& dX, double* dy, Blk& dZ, Blk& P, double mu) const;
  double dot(const Blk& A, const Blk& B) const {
    double s = A.b.cwiseProduct(B.b).sum();
    for (int j = 0; j < K_; ++j) s += A.s[j].cwiseProduct(B.s[j]).sum();
    return s;
  }

  const Quartic4& p4_;
  int K_, m_;
  const FreeTranslation* ft_;
  MatB C0_;  // C's first block: blockdiag(G0, M)
  std::array<Eigen::Vector3d, kMaxK> b_{};
  std::array<Mat4, kMaxK> C_;
  std::array<double, kMaxK> cmax_{};
  std::array<std::array<unsigned char, kMaxE>, kMaxM> fr_{}, fc_{};
  std::array<std::array<double, kMaxE>, kMaxM> fv_{};
  std::array<int, kMaxM> ne_{};
  std::array<std::array<unsigned char, 10>, kMaxK> sa_{}, sb_{};
  std::array<VecB, kMaxK> mv_;   // c_j(q) = mv_[j]^T v(q); (m_j; -b_j) with the translation
  std::array<double, 10> ct_{};  // 1 for v_t = q_a^2, else 2
};

// H_ij = tr(A_i X A_j Z^-1) summed over the blocks (lower triangle). With Y = Z^-1's and X's
// 10 x 10 blocks, m_j = the form of C_j on v, c_t = (1 or 2): A_(j, t) = (c_t / 2)(e_t m_j^T +
// m_j e_t^T) on the 10 x 10 block and -(E_ab + E_ba) (or -E_aa) on block j, so
//   H_(j,t),(k,u) = (c_t c_u / 4) [(X m_j)_u (Y m_k)_t + (m_j^T X m_k) Y_tu + (m_j^T Y m_k) X_tu
//                                  + (X m_k)_t (Y m_j)_u]  (+ block j's term when j = k),
//   H_i,(k,u) = (c_u / 2) [(K_i m_k)_u + (K_i^T m_k)_u],  K_i = X A_i Y  (i < 21, A_i sparse),
// and for i, i' < 21, H_ii' = sum_{(r, s, v) in A_i'} v K_i(s, r). Block j's term, from
// tr(E_pq X_j E_rs Y_j) = X_j(q, r) Y_j(s, p), sums the (at most four) entry pairs.
template <int NB>
SOSPNP_SCHUR_CLONES void BlockSdp<NB>::assemble_schur(const Blk& X, const Blk& Zinv, MatMM& H) const {
  const MatB& Xb = X.b;
  const MatB& Y = Zinv.b;
  const int K = K_;
  Eigen::Matrix<double, NB, kMaxK> XM, YM;
  for (int j = 0; j < K; ++j) {
    XM.col(j).setZero();
    YM.col(j).setZero();
    for (int c = 0; c < NB; ++c) {
      XM.col(j) += mv_[j][c] * Xb.col(c);
      YM.col(j) += mv_[j][c] * Y.col(c);
    }
  }
  for (int i = 0; i < 21; ++i) {
    const int ni = ne_[i];
    MatB Ki;
    for (int c = 0; c < NB; ++c) {
      double kc[NB] = {};
      for (int e = 0; e < ni; ++e) {
        const double w = fv_[i][e] * Y(fc_[i][e], c);
        const double* xp = &Xb.coeff(0, fr_[i][e]);
        for (int u = 0; u < NB; ++u) kc[u] += w * xp[u];
      }
      for (int u = 0; u < NB; ++u) Ki(u, c) = kc[u];
    }
    for (int j = i; j < 21; ++j) {
      double acc = 0;
      for (int f = 0; f < ne_[j]; ++f) acc += fv_[j][f] * Ki(fc_[j][f], fr_[j][f]);
      H(j, i) = acc;
    }
    for (int k = 0; k < K; ++k) {
      double v[10];  // (K_i + K_i^T) m_k
      for (int u = 0; u < 10; ++u) v[u] = Ki.col(u).dot(mv_[k]);
      for (int c = 0; c < NB; ++c) {
        const double w = mv_[k][c];
        const double* kc = &Ki.coeff(0, c);
        for (int u = 0; u < 10; ++u) v[u] += w * kc[u];
      }
      for (int u = 0; u < 10; ++u) H(21 + 10 * k + u, i) = 0.5 * ct_[u] * v[u];
    }
  }
  for (int j = 0; j < K; ++j)
    for (int k = j; k < K; ++k) {
      const double be = mv_[j].dot(XM.col(k)), al = mv_[j].dot(YM.col(k));
      for (int t = 0; t < 10; ++t) {
        double* col = &H.coeffRef(21 + 10 * k, 21 + 10 * j + t);
        const double xk = XM(t, k), yk = YM(t, k), ctq = 0.25 * ct_[t];
        for (int u = k == j ? t : 0; u < 10; ++u)
          col[u] = ctq * ct_[u] * (XM(u, j) * yk + be * Y(t, u) + al * Xb(t, u) + xk * YM(u, j));
      }
    }
  for (int j = 0; j < K; ++j) {
    const Mat4& Xj = X.s[j];
    const Mat4& Yj = Zinv.s[j];
    const int o = 21 + 10 * j;
    for (int t = 0; t < 10; ++t) {
      const int a = sa_[j][t], b = sb_[j][t];
      for (int u = t; u < 10; ++u) {
        const int c = sa_[j][u], d = sb_[j][u];
        // sum over the entries (p, q) of A_t and (r, s) of A_u (each -1) of X(q, r) Yj(s, p)
        double acc = Xj(b, c) * Yj(d, a);
        if (c != d) acc += Xj(b, d) * Yj(c, a);
        if (a != b) {
          acc += Xj(a, c) * Yj(d, b);
          if (c != d) acc += Xj(a, d) * Yj(c, b);
        }
        H(o + u, o + t) += acc;
      }
    }
  }
}

// HKM direction for the target X Z = mu I with correction W (as sdp.h):
//   H dy = rhs,  dZ = -A^T dy,  dX = mu Z^-1 - X - W - X dZ Z^-1 (symmetrised);  P = dZ Z^-1.
template <int NB>
void BlockSdp<NB>::direction(const Blk& X, const Blk& Zinv, const SchurFactor& Lm, const double* rhs,
                             const Blk* W, Blk& dX, double* dy, Blk& dZ, Blk& P, double mu) const {
  schur_solve(Lm, m_, rhs, dy);
  combine(dy, dZ);
  const auto blk = [&](const auto& x, const auto& zi, const auto* w, const auto& dz, auto& dx, auto& p) {
    p = dz * zi;
    auto T = (x * p).eval();
    if (w) T += *w;
    dx = mu * zi - x - 0.5 * (T + T.transpose());
  };
  blk(X.b, Zinv.b, W ? &W->b : nullptr, dZ.b, dX.b, P.b);
  for (int j = 0; j < K_; ++j) blk(X.s[j], Zinv.s[j], W ? &W->s[j] : nullptr, dZ.s[j], dX.s[j], P.s[j]);
}

// Dual start: S_j = eps I, gamma low enough for B(y0) to be positive definite; the primal
// start: the centre of the moments.
template <int NB>
void BlockSdp<NB>::start(Work& w) const {
  const Basis4& basis = Basis4::get();
  const double eps = 0.05;
  for (int j = 0; j < K_; ++j)
    for (int a = 0; a < 4; ++a) w.y[21 + 10 * j + basis.quad_index[a][a]] = eps;
  double g0 = 0.5;
  for (int tries = 0; tries < 40; ++tries) {
    w.y[0] = -g0;
    dual_slack(w.y.data(), w.Z);
    Eigen::LLT<MatB> ch(w.Z.b);
    if (ch.info() == Eigen::Success) break;
    g0 *= 2;
  }
  w.X.b.setZero();
  w.X.b.template topLeftCorner<10, 10>() = basis.centre;
  if constexpr (NB == 13)  // the moments of s: of the order of those of v
    w.X.b.template bottomRightCorner<3, 3>() = (basis.centre.trace() / 10) * Eigen::Matrix3d::Identity();
  for (int j = 0; j < K_; ++j) w.X.s[j] = 0.25 * Mat4::Identity();
}

template <int NB>
bool BlockSdp<NB>::factor_z(Work& w) const {
  if (!small::cholesky<NB>(w.Z.b, w.zb.f)) return false;
  for (int j = 0; j < K_; ++j)
    if (!small::cholesky<4>(w.Z.s[j], w.zs[j].f)) return false;
  return true;
}

// Z^-1, the Schur matrix and its factor, X's factors: false on a breakdown.
template <int NB>
bool BlockSdp<NB>::factor(Work& w) const {
  const int m = m_;
  small::lower_inverse<NB>(w.zb.f, w.zb.Li);
  small::inverse_from_linv<NB>(w.zb.Li, w.Zinv.b);
  for (int j = 0; j < K_; ++j) {
    small::lower_inverse<4>(w.zs[j].f, w.zs[j].Li);
    small::inverse_from_linv<4>(w.zs[j].Li, w.Zinv.s[j]);
  }
  assemble_schur(w.X, w.Zinv, w.H);
  bool ok = schur_cholesky(w.H, m, w.Lm);
  // Near the optimum the Schur matrix loses rank; a tiny diagonal shift keeps the direction
  // usable (dual feasibility is unaffected: Z is recomputed from y).
  if (!ok) {
    double dmax = 0;
    for (int i = 0; i < m; ++i) dmax = std::max(dmax, w.H(i, i));
    for (double shift = 1e-14; !ok && shift < 1e-6; shift *= 100) {
      for (int i = 0; i < m; ++i) w.H(i, i) += shift * dmax;
      ok = schur_cholesky(w.H, m, w.Lm);
    }
  }
  if (!ok) return false;
  if (!small::cholesky<NB>(w.X.b, w.xb.f)) return false;
  small::lower_inverse<NB>(w.xb.f, w.xb.Li);
  for (int j = 0; j < K_; ++j) {
    if (!small::cholesky<4>(w.X.s[j], w.xs4[j].f)) return false;
    small::lower_inverse<4>(w.xs4[j].f, w.xs4[j].Li);
  }
  return true;
}

// Largest step (capped) keeping each block PSD: the least over the blocks.
template <int NB>
double BlockSdp<NB>::step(const Work& w, bool primal, const Blk& D, double cap) const {
  double a = small::max_step_linv<NB>(primal ? w.xb.Li : w.zb.Li, D.b, cap);
  for (int j = 0; j < K_; ++j)
    a = std::min(a, small::max_step_linv<4>(primal ? w.xs4[j].Li : w.zs[j].Li, D.s[j], cap));
  return a;
}

// Mehrotra's predictor-corrector direction (w.dX, w.dy, w.dZ) and its step lengths.
template <int NB>
void BlockSdp<NB>::mehrotra_step(Work& w, double mu, const SdpOptions& opt, double& alpha_p,
                                 double& alpha_d) const {
  const int m = m_, K = K_;
  const int N = NB + 4 * K;
  // Predictor (affine scaling): target mu = 0; rhs = b.
  for (int i = 0; i < m; ++i) w.rhs[i] = i == 0 ? 1.0 : 0.0;
  direction(w.X, w.Zinv, w.Lm, w.rhs.data(), nullptr, w.dX, w.dy.data(), w.dZ, w.P, 0.0);
  const double ap = step(w, true, w.dX, 1.0);
  const double ad = step(w, false, w.dZ, 1.0);
  double mu_aff = (w.X.b + ap * w.dX.b).cwiseProduct(w.Z.b + ad * w.dZ.b).sum();
  for (int j = 0; j < K; ++j)
    mu_aff += (w.X.s[j] + ap * w.dX.s[j]).cwiseProduct(w.Z.s[j] + ad * w.dZ.s[j]).sum();
  mu_aff /= N;
  const double sigma = mehrotra_sigma(mu_aff, mu);

  // Corrector: centring towards sigma mu with the second-order term dXa dZa Z^-1.
  w.W.b = w.dX.b * w.P.b;
  for (int j = 0; j < K; ++j) w.W.s[j] = w.dX.s[j] * w.P.s[j];
  apply(w.Zinv, w.t1.data());
  apply(w.W, w.t2.data());
  for (int i = 0; i < m; ++i) w.rhs[i] = (i == 0 ? 1.0 : 0.0) - (sigma * mu) * w.t1[i] + w.t2[i];
  direction(w.X, w.Zinv, w.Lm, w.rhs.data(), &w.W, w.dX, w.dy.data(), w.dZ, w.P, sigma * mu);
  const double frac = opt.step_fraction;
  alpha_p = frac * step(w, true, w.dX, 1.0 / frac);
  alpha_d = frac * step(w, false, w.dZ, 1.0 / frac);
}

// X += alpha_p dX, y += alpha_d dy (half that if rounding pushed Z out): false if Z still is.
template <int NB>
bool BlockSdp<NB>::take_step(Work& w, double alpha_p, double alpha_d) const {
  const int m = m_;
  w.X.b += alpha_p * w.dX.b;
  w.X.b = 0.5 * (w.X.b + w.X.b.transpose()).eval();
  for (int j = 0; j < K_; ++j) {
    w.X.s[j] += alpha_p * w.dX.s[j];
    w.X.s[j] = 0.5 * (w.X.s[j] + w.X.s[j].transpose()).eval();
  }
  for (int i = 0; i < m; ++i) w.y[i] += alpha_d * w.dy[i];
  dual_slack(w.y.data(), w.Z);
  if (factor_z(w)) return true;
  for (int i = 0; i < m; ++i) w.y[i] -= 0.5 * alpha_d * w.dy[i];
  dual_slack(w.y.data(), w.Z);
  return factor_z(w);
}

template <int NB>
LocalizedOutput BlockSdp<NB>::finish(const Work& w, SdpStatus st, int it, bool stopped_early) const {
  LocalizedOutput out;
  out.stopped_early = stopped_early;
  out.status = st;
  out.iterations = it;
  out.gamma = w.y[0];
  out.moments = w.X.b.template topLeftCorner<10, 10>();
  out.lower_bound = std::max(w.best, bound_of(w.Z, w.y[0]));
  return out;
}

template <int NB>
LocalizedOutput BlockSdp<NB>::solve(const SdpOptions& opt, double stop_at) const {
  const int m = m_, K = K_;
  const int N = NB + 4 * K;
  Work w;
  start(w);
  if (!factor_z(w)) return finish(w, SdpStatus::kInfeasibleStart, 0);
  IpmStopRule rule;
  for (int it = 0; it < opt.max_iterations; ++it) {
    apply(w.X, w.t1.data());
    double pinf = 1.0 - w.t1[0];
    pinf *= pinf;
    for (int i = 1; i < m; ++i) pinf += w.t1[i] * w.t1[i];
    pinf = std::sqrt(pinf);
    const double xz = dot(w.X, w.Z);
    const double mu = xz / N;
    if (!std::isfinite(xz)) return finish(w, SdpStatus::kNumericalError, it);
    if (rule.done(it, xz, pinf, opt)) return finish(w, SdpStatus::kConverged, it);
    // Early stop: every dual iterate is feasible, so its bound is rigorous (LB <= gamma first).
    if (it > 0 && w.y[0] >= stop_at) {
      w.best = std::max(w.best, bound_of(w.Z, w.y[0]));
      if (w.best >= stop_at) return finish(w, SdpStatus::kConverged, it, true);
    }
    if (!factor(w)) return finish(w, ipm_breakdown(xz, opt), it);
    double alpha_p, alpha_d;
    mehrotra_step(w, mu, opt, alpha_p, alpha_d);
    bool finite = std::isfinite(alpha_p) && std::isfinite(alpha_d) && w.dX.b.allFinite();
    for (int i = 0; i < m; ++i) finite = finite && std::isfinite(w.dy[i]);
    if (!finite || !take_step(w, alpha_p, alpha_d)) return finish(w, ipm_breakdown(xz, opt), it);
  }
  return finish(w, SdpStatus::kMaxIterations, opt.max_iterations);
}

}  // namespace

bool make_free_translation(const Eigen::Matrix3d& M, FreeTranslation& out) {
  const Eigen::Matrix3d Ms = 0.5 * (M + M.transpose());
  if (!Ms.allFinite()) return false;
  const Eigen::LLT<Eigen::Matrix3d> ch(Ms);
  if (ch.info() != Eigen::Success) return false;
  const Eigen::Matrix3d W0 = ch.solve(Eigen::Matrix3d::Identity());
  const Eigen::Matrix3d W0s = 0.5 * (W0 + W0.transpose());
  // W >= M^-1 iff M >= W^-1 iff W M W - W PSD (W PD): proven by a Cholesky factor, with a
  // margin for its rounding, of the inflated inverse.
  bool ok = false;
  for (double delta = 1e-10; delta <= 1e-3 && !ok; delta *= 100) {
    const Eigen::Matrix3d W = (1 + delta) * W0s;
    Eigen::Matrix3d D = W * Ms * W - W;
    D = 0.5 * (D + D.transpose()).eval();
    const double margin = 1e-13 * (W * Ms * W).norm();
    if (Eigen::LLT<Eigen::Matrix3d>(D - margin * Eigen::Matrix3d::Identity()).info() == Eigen::Success) {
      out.W = W;
      ok = true;
    }
  }
  if (!ok) return false;
  // lambda_min(M) >= lmin > 0: a Cholesky factor of M - lmin I.
  const double l0 = symmetric_eigenvalues<3>(Ms)[0];
  for (double f = 1 - 1e-8; f > 0.5; f -= 0.1) {
    const double l = f * l0;
    if (l > 0 && Eigen::LLT<Eigen::Matrix3d>(Ms - l * Eigen::Matrix3d::Identity()).info() == Eigen::Success) {
      out.M = Ms;
      out.lmin = l;
      return true;
    }
  }
  return false;
}

LocalizedOutput localized_bound_n(const Quartic4& p4, const Eigen::Matrix4d* C, int K, const SdpOptions& opt,
                                  double stop_at, const FreeTranslation* ft, const Eigen::Vector3d* b) {
  if (K < 1 || K > kLocalizedMaxConstraints) throw std::invalid_argument("localized_bound_n: K out of range");
  if (ft) {
    if (!b) throw std::invalid_argument("localized_bound_n: translation coefficients missing");
    const BlockSdp<13> sdp(p4, C, K, ft, b);
    return sdp.solve(opt, stop_at);
  }
  const BlockSdp<10> sdp(p4, C, K, nullptr, nullptr);
  return sdp.solve(opt, stop_at);
}

}  // namespace sospnp::detail
