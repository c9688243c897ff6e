// The core of the minimal solvers of points and lines (geometry/plane_constraints.h): all real poses
// with n_k^T (R P_k + t) = 0, k = 1..6 (docs/lines.md, "Minimal solvers").
//
// The six equations are linear in (vec R, t): A vec(R) + B t = 0, A (6 x 9) with rows
// (P_k kron n_k)^T, B (6 x 3) with rows n_k^T. The 3-dim left null space W of B (W B = 0)
// eliminates t: W A vec(R) = 0, three linear equations on R; then t = -B^+ A vec(R). With the
// quaternion, R(q) = |q|^2 rot(q) is quadratic in q, so the three equations are three quadrics
// f_i(q) = q^T F_i q in P^3: at most 8 solutions (Bezout). Those of P3P-like mixes that are not
// poses lie on the cone q^T q = 0, so they are never real.
//
// The quadrics are dehomogenised, q = (1, x, y, z), after a fixed rotation R0 of the world frame
// (a pose with R R0^T a half-turn would put w = 0 at infinity), and solved by an action matrix.
// The Macaulay matrix of the 30 products f_i * m (m a monomial of degree <= 2) over the 35
// monomials of degree <= 4 spans the ideal in degree 4; for a complete intersection of three
// generic quadrics the quotient has the basis {1, x, y, z, xz, yz, z^2, z^3} (the standard
// monomials in grevlex; 8 = the Hilbert function at degree 4). Least squares on the other 27
// columns reduces the monomials of degree <= 4 to the basis. The multiplication by z leaves the
// basis only at x z^2, y z^2, z^4, whose reductions are three relations alpha_i(z) x +
// beta_i(z) y + gamma_i(z) = 0: det [alpha beta gamma] = 0 is a monic octic in z, its real roots
// isolated by Sturm counts, (x, y) then by least squares. Fallback (roots not isolated, or an odd
// count): the 8 x 8 matrix T of multiplication by a random linear form a, T v(s) =
// a(s) v(s), v(s) the basis monomials at s, whose real eigenvalues give the solutions (v with
// v_0 = 1). Both polished by Newton on the f_i; t is recovered. A count of real solutions that
// is odd or zero (one lost to rounding: complex ones come in pairs) retries in a second frame R0.
//
// The least squares is formed on the Macaulay matrix's known pattern (A^T A and A^T B as sums of
// the 10 x 10 Gram matrix of the quadrics' terms) and solved by a right-looking Cholesky; the Sturm
// root isolation (octic_real_roots, plane_constraints.h) also serves P3L's own octic (p3l.cc).
//
// Assumes: generic data (distinct solutions); near-degenerate input loses solutions, never
// returns wrong ones (each pose is checked on the six equations). Two solutions with nearly the
// same z make a near-double root of the octic, which rounding can turn into a complex pair: on
// exact random samples the true pose was missed in 1.4-2.3e-4 of them, against 0.2-0.9e-4 by
// the eigenvalues alone, for 1.5x less time (a harness over 100000 samples of each kind; now
// `python bench/bench_minimal.py --misses 100000`: 1.9-2.9e-4 on its samples).
#include "geometry/plane_constraints.h"

#include <Eigen/Dense>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace sospnp::detail {

namespace {

constexpr int kMonomials = 35;  // degree <= 4 in (x, y, z)
constexpr int kRows = 30;       // 3 quadrics x 10 monomials of degree <= 2

// The monomials x^a y^b z^c of degree <= 4, by degree, and the index of each exponent triple.
struct Monomials {
  std::array<std::array<int, 3>, kMonomials> exp{};
  int index[5][5][5];
  Monomials() {
    int k = 0;
    for (int d = 0; d <= 4; ++d)
      for (int a = d; a >= 0; --a)
        for (int b = d - a; b >= 0; --b) {
          const int c = d - a - b;
          exp[k] = {a, b, c};
          index[a][b][c] = k++;
        }
  }
  int at(int a, int b, int c) const { return index[a][b][c]; }
};

const Monomials& monomials() {
  static const Monomials m;
  return m;
}

// The symmetric 4x4 forms M_e with R(q)_e = q^T M_e q (e = r + 3 c, column-major), q = (w, x, y, z).
std::array<Eigen::Matrix4d, 9> rotation_forms() {
  std::array<Eigen::Matrix4d, 9> M;
  for (auto& m : M) m.setZero();
  auto set = [&](int r, int c, int i, int j, double v) {  // adds v q_i q_j
    Eigen::Matrix4d& m = M[r + 3 * c];
    m(i, j) += 0.5 * v;
    m(j, i) += 0.5 * v;
  };
  set(0, 0, 0, 0, 1), set(0, 0, 1, 1, 1), set(0, 0, 2, 2, -1), set(0, 0, 3, 3, -1);
  set(1, 1, 0, 0, 1), set(1, 1, 1, 1, -1), set(1, 1, 2, 2, 1), set(1, 1, 3, 3, -1);
  set(2, 2, 0, 0, 1), set(2, 2, 1, 1, -1), set(2, 2, 2, 2, -1), set(2, 2, 3, 3, 1);
  set(0, 1, 1, 2, 2), set(0, 1, 0, 3, -2);  // R01 = 2 (xy - wz)
  set(1, 0, 1, 2, 2), set(1, 0, 0, 3, 2);   // R10 = 2 (xy + wz)
  set(0, 2, 1, 3, 2), set(0, 2, 0, 2, 2);   // R02 = 2 (xz + wy)
  set(2, 0, 1, 3, 2), set(2, 0, 0, 2, -2);  // R20 = 2 (xz - wy)
  set(1, 2, 2, 3, 2), set(1, 2, 0, 1, -2);  // R12 = 2 (yz - wx)
  set(2, 1, 2, 3, 2), set(2, 1, 0, 1, 2);   // R21 = 2 (yz + wx)
  return M;
}

Eigen::Matrix3d rot(const Eigen::Vector4d& q) {
  const Eigen::Vector4d u = q.normalized();
  return Eigen::Quaterniond(u[0], u[1], u[2], u[3]).toRotationMatrix();
}

// The fixed frame rotations R0 (arbitrary, non-special): the second is tried when the first
// gives an odd number of real solutions (complex ones come in conjugate pairs, so one was lost).
const Eigen::Matrix3d& frame_rotation(int k) {
  static const Eigen::Matrix3d R0[2] = {rot(Eigen::Vector4d(0.71, 0.33, -0.52, 0.27)),
                                        rot(Eigen::Vector4d(-0.24, 0.61, 0.45, -0.6))};
  return R0[k];
}

// The Macaulay matrix of the dehomogenised quadrics (q = (1, x, y, z)): row 3 r + i is f_i times
// the r-th monomial of degree <= 2; the term q_u q_v of f_i lands in the column of that monomial
// times q_u q_v (q_0 = 1), with the factor 2 off the diagonal. The columns, once.
struct MacaulayColumns {
  int col[10][4][4];
  MacaulayColumns() {
    const Monomials& mo = monomials();
    for (int r = 0; r < 10; ++r)  // the monomials of degree <= 2 are the first 10
      for (int u = 0; u < 4; ++u)
        for (int v = 0; v < 4; ++v) {
          std::array<int, 3> e = mo.exp[r];
          if (u > 0) ++e[u - 1];
          if (v > 0) ++e[v - 1];
          col[r][u][v] = mo.at(e[0], e[1], e[2]);
        }
  }
};

Eigen::Matrix<double, kRows, kMonomials> macaulay(const std::array<Eigen::Matrix4d, 3>& F) {
  static const MacaulayColumns mc;
  Eigen::Matrix<double, kRows, kMonomials> M = Eigen::Matrix<double, kRows, kMonomials>::Zero();
  for (int r = 0; r < 10; ++r)
    for (int u = 0; u < 4; ++u)
      for (int v = u; v < 4; ++v) {
        const int c = mc.col[r][u][v];
        const double k = u == v ? 1 : 2;
        for (int i = 0; i < 3; ++i) M(3 * r + i, c) += k * F[i](u, v);
      }
  return M;
}

// Newton on f_i(1, x, y, z) = 0; the residual max_i |f_i| / |q|^2 at the end.
double polish(const std::array<Eigen::Matrix4d, 3>& F, Eigen::Vector4d& q) {
  double res = 0;
  for (int it = 0; it < 8; ++it) {
    Eigen::Vector3d f;
    Eigen::Matrix3d J;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector4d g = F[i] * q;
      f[i] = q.dot(g);
      J.row(i) = 2 * g.tail<3>().transpose();
    }
    res = f.cwiseAbs().maxCoeff() / q.squaredNorm();
    if (res < 1e-15) break;
    const Eigen::Vector3d d = J.partialPivLu().solve(f);
    if (!d.allFinite()) break;
    q.tail<3>() -= d;
  }
  return res;
}

// The standard monomials of the quotient (grevlex, x > y > z, generic quadrics: the leading
// terms are x^2, xy, y^2 in degree 2 and xz^2, yz^2 in degree 3): its basis, 8 monomials.
constexpr int kBasis[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1},
                              {1, 0, 1}, {0, 1, 1}, {0, 0, 2}, {0, 0, 3}};

// The columns of the Macaulay matrix: for each monomial its place among the 27 others (>= 0) or
// in the basis (-1 - k).
struct Split {
  int place[kMonomials];
  Split() {
    const Monomials& mo = monomials();
    constexpr int kUnset = kMonomials;
    for (int& p : place) p = kUnset;
    for (int k = 0; k < 8; ++k) place[mo.at(kBasis[k][0], kBasis[k][1], kBasis[k][2])] = -1 - k;
    int n = 0;
    for (int& p : place)
      if (p == kUnset) p = n++;
  }
};

// The 8 x 8 action matrix of a = a0 + a1 x + a2 y + a3 z on the basis: T v(s) = a(s) v(s) for
// the basis monomials v(s) of each solution s. Every other monomial m of degree <= 4 is reduced
// to the basis through the Macaulay matrix [A | B] (its other columns, its basis columns): the
// rows W of the left inverse of A (W A = I) make m + (W B)_m . basis an element of the ideal.
bool action_matrix(const std::array<Eigen::Matrix4d, 3>& F, Eigen::Matrix<double, 8, 8>& T) {
  static const Split sp;
  const Monomials& mo = monomials();
  const Eigen::Matrix<double, kRows, kMonomials> M = macaulay(F);
  Eigen::Matrix<double, kRows, kMonomials - 8> A;
  Eigen::Matrix<double, kRows, 8> B;
  for (int c = 0; c < kMonomials; ++c) {
    if (sp.place[c] >= 0)
      A.col(sp.place[c]) = M.col(c);
    else
      B.col(-1 - sp.place[c]) = M.col(c);
  }
  Eigen::Matrix<double, kMonomials - 8, kMonomials - 8> AtA;
  AtA.setZero();
  AtA.selfadjointView<Eigen::Lower>().rankUpdate(A.transpose());  // the lower half, read by LLT
  const Eigen::LLT<Eigen::Matrix<double, kMonomials - 8, kMonomials - 8>> llt(AtA);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, kMonomials - 8, 8> C = llt.solve(A.transpose() * B);
  const double a[4] = {0.31, 0.83, -0.57, 0.69};
  T.setZero();
  for (int k = 0; k < 8; ++k)
    for (int v = 0; v < 4; ++v) {
      int e[3] = {kBasis[k][0], kBasis[k][1], kBasis[k][2]};
      if (v > 0) ++e[v - 1];
      const int p = sp.place[mo.at(e[0], e[1], e[2])];
      if (p < 0)
        T(k, -1 - p) += a[v];
      else
        T.row(k) -= a[v] * C.row(p);
    }
  return T.allFinite();
}

// The nonzero pattern of the Macaulay matrix's rows (the same for every F): row 3 r + i has
// its 10 terms in the columns of the monomial r times q_u q_v (u <= v), split into the places of
// A (the 27 non-basis columns) and of B (the basis).
struct RowPattern {
  int nA[10], nB[10];
  int a_col[10][10], a_term[10][10];  // place in A, index of the term (u, v)
  int b_col[10][10], b_term[10][10];
  int term_u[10], term_v[10];
  RowPattern() {
    static const MacaulayColumns mc;
    static const Split sp;
    int t = 0;
    for (int u = 0; u < 4; ++u)
      for (int v = u; v < 4; ++v) term_u[t] = u, term_v[t] = v, ++t;
    for (int r = 0; r < 10; ++r) {
      nA[r] = nB[r] = 0;
      for (int k = 0; k < 10; ++k) {
        const int p = sp.place[mc.col[r][term_u[k]][term_v[k]]];
        if (p >= 0)
          a_col[r][nA[r]] = p, a_term[r][nA[r]++] = k;
        else
          b_col[r][nB[r]] = -1 - p, b_term[r][nB[r]++] = k;
      }
    }
  }
};

// Cholesky A = L L^T in place on the lower half, right-looking: each column scales, then updates
// the trailing block by independent multiply-adds down contiguous columns (vectorised; the
// left-looking dot products were chains of dependent ones, and Eigen's LLT at this fixed size
// goes through blocked GEMV/GEMM and packed triangular paths). False unless every pivot is
// positive (as Eigen::LLT's info()).
template <int N>
bool cholesky_lower(Eigen::Matrix<double, N, N>& A) {
  for (int j = 0; j < N; ++j) {
    const double d = A(j, j);
    if (!(d > 0)) return false;
    const double r = std::sqrt(d), inv = 1 / r;
    A(j, j) = r;
    for (int i = j + 1; i < N; ++i) A(i, j) *= inv;
    for (int k = j + 1; k < N; ++k) {
      const double lk = A(k, j);
      for (int i = k; i < N; ++i) A(i, k) -= A(i, j) * lk;
    }
  }
  return true;
}

// (L L^T)^-1 [e_p0 e_p1 e_p2] by the two substitutions, the three right-hand sides together and
// column by column (updates, not dependent dot products).
template <int N>
Eigen::Matrix<double, N, 3> cholesky_solve_units(const Eigen::Matrix<double, N, N>& L, const int p[3]) {
  Eigen::Matrix<double, N, 3> Y = Eigen::Matrix<double, N, 3>::Zero();
  for (int c = 0; c < 3; ++c) Y(p[c], c) = 1;
  for (int j = 0; j < N; ++j) {  // L Z = E
    const double inv = 1 / L(j, j);
    for (int c = 0; c < 3; ++c) {
      const double z = Y(j, c) *= inv;
      if (z != 0)
        for (int i = j + 1; i < N; ++i) Y(i, c) -= L(i, j) * z;
    }
  }
  for (int j = N - 1; j >= 0; --j) {  // L^T Y = Z
    const double inv = 1 / L(j, j);
    for (int c = 0; c < 3; ++c) {
      const double y = Y(j, c) *= inv;
      for (int i = 0; i < j; ++i) Y(i, c) -= L(j, i) * y;
    }
  }
  return Y;
}

// The least squares below on the known pattern: row 3 r + i of the Macaulay matrix holds the
// term k of f_i, coef_i[k], in the column of monomial r times term k, the same for the three
// quadrics. So (A^T A)(c, c') = sum over the (r, k, l) landing there of G(k, l), with the 10 x 10
// Gram matrix G(k, l) = sum_i coef_i[k] coef_i[l], and (A^T B)(c, b) likewise: both are sums of
// entries of G, listed once here (the lower half of A^T A).
struct GramPattern {
  struct Entry {
    unsigned char row, col, g;  // the target (row, col) and k * 10 + l
  };
  Entry ata[10 * 55], atb[10 * 100];
  int n_ata = 0, n_atb = 0;
  GramPattern() {
    static const RowPattern rp;
    for (int r = 0; r < 10; ++r)
      for (int a = 0; a < rp.nA[r]; ++a) {
        const int ca = rp.a_col[r][a], ka = rp.a_term[r][a];
        for (int b = 0; b < rp.nA[r]; ++b)
          if (rp.a_col[r][b] <= ca)
            ata[n_ata++] = {static_cast<unsigned char>(ca), static_cast<unsigned char>(rp.a_col[r][b]),
                            static_cast<unsigned char>(10 * ka + rp.a_term[r][b])};
        for (int b = 0; b < rp.nB[r]; ++b)
          atb[n_atb++] = {static_cast<unsigned char>(ca), static_cast<unsigned char>(rp.b_col[r][b]),
                          static_cast<unsigned char>(10 * ka + rp.b_term[r][b])};
      }
  }
};

// The reductions of x z^2, y z^2 and z^4 to the basis (rows of C; see action_matrix): at every
// solution, m(s) + c_m . v(s) = 0. The three rows of the multiplication by z that leave the basis:
// C3 = Y^T A^T B with Y = (A^T A)^-1 [e_p] (A^T A symmetric), by Cholesky.
bool z_reductions(const std::array<Eigen::Matrix4d, 3>& F, Eigen::Matrix<double, 3, 8>& C3) {
  static const Split sp;
  static const RowPattern rp;
  static const GramPattern gp;
  const Monomials& mo = monomials();
  constexpr int kA = kMonomials - 8;
  Eigen::Matrix<double, 3, 10> coef;  // term k of f_i: the factor 2 off the diagonal
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 10; ++k) {
      const int u = rp.term_u[k], v = rp.term_v[k];
      coef(i, k) = (u == v ? 1 : 2) * F[i](u, v);
    }
  const Eigen::Matrix<double, 10, 10> G = coef.transpose() * coef;
  Eigen::Matrix<double, kA, kA> AtA = Eigen::Matrix<double, kA, kA>::Zero();
  for (int e = 0; e < gp.n_ata; ++e) AtA(gp.ata[e].row, gp.ata[e].col) += G.data()[gp.ata[e].g];
  if (!cholesky_lower(AtA)) return false;
  const int places[3] = {sp.place[mo.at(1, 0, 2)], sp.place[mo.at(0, 1, 2)], sp.place[mo.at(0, 0, 4)]};
  const Eigen::Matrix<double, kA, 3> Y = cholesky_solve_units(AtA, places);
  C3.setZero();
  for (int e = 0; e < gp.n_atb; ++e)
    C3.col(gp.atb[e].col) += G.data()[gp.atb[e].g] * Y.row(gp.atb[e].row).transpose();
  return C3.allFinite();
}

// Polynomials in z of degree < 9, coefficient k of z^k.
using Poly9 = std::array<double, 9>;

Poly9 poly_mul(const Poly9& a, const Poly9& b) {
  Poly9 c{};
  for (int i = 0; i < 9; ++i)
    for (int j = 0; i + j < 9; ++j) c[i + j] += a[i] * b[j];
  return c;
}

// The octic det [alpha_i, beta_i, gamma_i] (i = x z^2, y z^2, z^4 rows) in z: at a solution
// alpha_i x + beta_i y + gamma_i = 0 for all three rows, so (x, y, 1) is a null vector.
void row_polys(const Eigen::Matrix<double, 3, 8>& C3, Poly9 P[3][3]) {
  for (int i = 0; i < 3; ++i) {
    Poly9 a{}, b{}, g{};  // v = (1, x, y, z, xz, yz, z^2, z^3)
    a[0] = C3(i, 1), a[1] = C3(i, 4);
    b[0] = C3(i, 2), b[1] = C3(i, 5);
    g[0] = C3(i, 0), g[1] = C3(i, 3), g[2] = C3(i, 6), g[3] = C3(i, 7);
    if (i == 0) a[2] += 1;  // x z^2
    if (i == 1) b[2] += 1;  // y z^2
    if (i == 2) g[4] += 1;  // z^4
    P[i][0] = a, P[i][1] = b, P[i][2] = g;
  }
}

Poly9 det3(const Poly9 P[3][3]) {
  Poly9 d{};
  for (int c = 0; c < 3; ++c) {  // expansion along the first row
    const int c1 = (c + 1) % 3, c2 = (c + 2) % 3;
    const Poly9 minor_ = poly_mul(P[1][c1], P[2][c2]), other = poly_mul(P[1][c2], P[2][c1]);
    Poly9 m{};
    for (int k = 0; k < 9; ++k) m[k] = minor_[k] - other[k];
    const Poly9 t = poly_mul(P[0][c], m);
    for (int k = 0; k < 9; ++k) d[k] += t[k];
  }
  return d;
}

double horner(const double* p, int deg, double x) {
  double v = p[deg];
  for (int k = deg - 1; k >= 0; --k) v = v * x + p[k];
  return v;
}

// The Sturm sequence of p (degree 8): p, p', then minus the remainders; deg[k] the degree of
// member k (a remainder whose leading coefficients vanish to rounding drops its degree).
struct Sturm {
  double s[9][9] = {};
  int deg[9] = {};
  int len = 0;
  explicit Sturm(const Poly9& p) {
    for (int k = 0; k < 9; ++k) s[0][k] = p[k];
    deg[0] = 8;
    for (int k = 1; k < 9; ++k) s[1][k - 1] = k * p[k];
    deg[1] = 7;
    len = 2;
    while (len < 9 && deg[len - 1] > 0) {
      double r[9];
      const double* a = s[len - 2];
      const double* b = s[len - 1];
      const int da = deg[len - 2], db = deg[len - 1];
      for (int k = 0; k <= da; ++k) r[k] = a[k];
      for (int k = da; k >= db; --k) {  // long division of a by b
        const double f = r[k] / b[db];
        for (int j = 0; j <= db; ++j) r[k - db + j] -= f * b[j];
      }
      double amax = 0, scale = 0;
      for (int k = 0; k <= da; ++k) amax = std::max(amax, std::abs(a[k]));
      int dr = db - 1;  // coefficients at rounding level (relative to the dividend) are zeros
      while (dr >= 0 && !(std::abs(r[dr]) > 1e-13 * amax)) --dr;
      for (int k = 0; k <= dr; ++k) scale = std::max(scale, std::abs(r[k]));
      if (dr < 0) break;  // b divides a: p has a multiple root, the chain ends here
      for (int k = 0; k <= dr; ++k) s[len][k] = -r[k] / scale;
      deg[len++] = dr;
    }
  }
  // The sign changes of the chain at x. Every member by Horner on all 9 coefficients at once
  // (the rows past a member's degree are zeros): 9 independent chains that vectorise, where one
  // Horner per member is a chain of dependent multiply-adds.
  int changes(double x) const {
    double v[9];
    for (int k = 0; k < 9; ++k) v[k] = s[k][8];
    for (int i = 7; i >= 0; --i)
      for (int k = 0; k < 9; ++k) v[k] = v[k] * x + s[k][i];
    int n = 0;
    double last = 0;
    for (int k = 0; k < len; ++k) {
      if (v[k] == 0) continue;
      if (last != 0 && (v[k] > 0) != (last > 0)) ++n;
      last = v[k];
    }
    return n;
  }
};

// The one root of p in [lo, hi] (p(lo), p(hi) of opposite signs): Newton while it stays in the
// bracket and at least halves the step before last, else bisection (Numerical Recipes' rtsafe:
// far from the root an octic's Newton steps shrink by 1/8 only, up to ~40 of them). Newton's
// error after a step is about the square of the step, so a step below 1e-12 (relative) leaves
// the root at rounding level: stop there (further steps only thrash in p's rounding noise).
double bracketed_root(const Poly9& p, double lo, double hi) {
  double flo = horner(p.data(), 8, lo);
  double x = 0.5 * (lo + hi), dxold = hi - lo, dx = dxold;
  for (int it = 0; it < 100; ++it) {
    double f = p[8], d = 0;  // p(x) and p'(x) in one pass
    for (int k = 7; k >= 0; --k) d = d * x + f, f = f * x + p[k];
    if (f == 0) return x;
    if ((f > 0) == (flo > 0))
      lo = x, flo = f;
    else
      hi = x;
    double xn = x - f / d;
    if (!(xn > lo && xn < hi) || std::abs(2 * f) > std::abs(dxold * d)) xn = 0.5 * (lo + hi);
    dxold = dx, dx = xn - x;
    if (std::abs(dx) <= 1e-12 * (1 + std::abs(x)) || hi - lo <= 1e-15 * (1 + std::abs(x))) return xn;
    x = xn;
  }
  return x;
}

}  // namespace

// The real roots of the monic octic p (geometry/plane_constraints.h).
unsigned& minimal_branches() {
  thread_local unsigned bits = 0;
  return bits;
}

bool octic_real_roots(const std::array<double, 9>& p, OcticRoots& roots) {
  double bound = 0;  // Fujiwara: every root has |z| <= 2 max_k |p_{8-k}|^(1/k) (p monic)
  for (int k = 1; k <= 8; ++k) bound = std::max(bound, std::pow(std::abs(p[8 - k]), 1.0 / k));
  bound = 2 * bound * (1 + 1e-12) + 1e-300;  // a root on the bound stays inside
  if (!std::isfinite(bound)) return false;
  const Sturm st(p);
  struct Interval {
    double lo, hi;
    int clo, chi;
  };
  Interval stack[64];
  int top = 0;
  stack[top++] = {-bound, bound, st.changes(-bound), st.changes(bound)};
  while (top > 0) {
    const Interval I = stack[--top];
    const int count = I.clo - I.chi;
    if (count <= 0) continue;
    if (count == 1) {
      const double flo = horner(p.data(), 8, I.lo), fhi = horner(p.data(), 8, I.hi);
      if ((flo > 0) != (fhi > 0) && flo != 0 && fhi != 0) {
        roots.add(bracketed_root(p, I.lo, I.hi));
        continue;
      }
    }
    if (I.hi - I.lo <= 1e-14 * (1 + std::abs(I.lo))) {  // a cluster narrower than rounding
      for (int k = 0; k < count; ++k) roots.add(0.5 * (I.lo + I.hi));
      continue;
    }
    if (top + 2 > 64) return false;
    const double mid = 0.5 * (I.lo + I.hi);
    const int cm = st.changes(mid);
    if (cm > I.clo || cm < I.chi) return false;
    stack[top++] = {I.lo, mid, I.clo, cm};
    stack[top++] = {mid, I.hi, cm, I.chi};
  }
  return true;
}

namespace {

// Adds q (polished, checked, not a duplicate) to out.
void add_solution(const std::array<Eigen::Matrix4d, 3>& F, Eigen::Vector4d q,
                  std::vector<Eigen::Vector4d>& out) {
  if (!(polish(F, q) < 1e-10) || !q.allFinite()) return;
  for (const Eigen::Vector4d& o : out)
    if ((o - q).norm() < 1e-9 * q.norm()) return;
  out.push_back(q);
}

// The real solutions by the univariate octic in z (the multiplication by z on the basis):
// each real root z, then (x, y) from the three linear rows by least squares. False when the
// roots could not be isolated.
bool solve_quadrics_octic(const std::array<Eigen::Matrix4d, 3>& F, std::vector<Eigen::Vector4d>& out) {
  Eigen::Matrix<double, 3, 8> C3;
  if (!z_reductions(F, C3)) return false;
  Poly9 P[3][3];
  row_polys(C3, P);
  const Poly9 d = det3(P);
  if (!(std::abs(d[8]) > 0)) return false;
  Poly9 p;
  for (int k = 0; k < 9; ++k) p[k] = d[k] / d[8];
  OcticRoots zs;
  if (!octic_real_roots(p, zs)) return false;
  for (int r = 0; r < zs.n; ++r) {
    const double z = zs.z[r];
    Eigen::Matrix<double, 3, 2> Mxy;
    Eigen::Vector3d rhs;
    for (int i = 0; i < 3; ++i) {
      Mxy(i, 0) = horner(P[i][0].data(), 8, z);
      Mxy(i, 1) = horner(P[i][1].data(), 8, z);
      rhs[i] = -horner(P[i][2].data(), 8, z);
    }
    // least squares by the 2 x 2 normal equations (Newton polishes the solution after)
    const Eigen::Matrix2d MtM = Mxy.transpose() * Mxy;
    const Eigen::Vector2d Mtr = Mxy.transpose() * rhs;
    const double det = MtM(0, 0) * MtM(1, 1) - MtM(0, 1) * MtM(1, 0);
    const Eigen::Vector2d xy(MtM(1, 1) * Mtr[0] - MtM(0, 1) * Mtr[1],
                             MtM(0, 0) * Mtr[1] - MtM(1, 0) * Mtr[0]);
    if (!(std::abs(det) > 0)) continue;
    add_solution(F, Eigen::Vector4d(1, xy[0] / det, xy[1] / det, z), out);
  }
  return true;
}

// The real solutions q = (1, x, y, z) of the three quadrics: by the octic, else (roots not
// isolated, or an odd count: rounding lost a root) by the eigenvalues of the 8 x 8 action
// matrix. None at all is taken from the octic (outlier samples often have no real pose; the
// caller retries in a second frame).
std::vector<Eigen::Vector4d> solve_quadrics(const std::array<Eigen::Matrix4d, 3>& F) {
  std::vector<Eigen::Vector4d> out;
  if (solve_quadrics_octic(F, out) && out.size() % 2 == 0) return out;
  out.clear();
  Eigen::Matrix<double, 8, 8> T;
  if (!action_matrix(F, T)) return out;
  // The eigenvalues, then for each real one the eigenvector with v_0 = 1 (the monomial 1):
  // (T - lambda I) v = 0 on the columns 1..7, from rows 1..7.
  const Eigen::EigenSolver<Eigen::Matrix<double, 8, 8>> es(T, false);
  if (es.info() != Eigen::Success) return out;
  const double scale = T.cwiseAbs().maxCoeff();
  for (int s = 0; s < 8; ++s) {
    const std::complex<double> lambda = es.eigenvalues()[s];
    if (std::abs(lambda.imag()) > 1e-6 * (scale + std::abs(lambda))) continue;
    Eigen::Matrix<double, 8, 8> D = T;
    D.diagonal().array() -= lambda.real();
    const Eigen::Matrix<double, 7, 1> v =
        D.bottomRightCorner<7, 7>().partialPivLu().solve(-D.col(0).tail<7>());
    add_solution(F, Eigen::Vector4d(1, v[0], v[1], v[2]), out);
  }
  return out;
}

}  // namespace

Eigen::Matrix<double, 3, 2> point_plane_normals(const Eigen::Vector3d& u0) {
  const Eigen::Vector3d u = u0.normalized();
  Eigen::Vector3d a = std::abs(u[0]) < 0.6 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  a = (a - u.dot(a) * u).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B << a, u.cross(a);
  return B;
}

namespace {

// One attempt in the frame R0 (see above): the poses, of which `lost` says whether the count of
// real solutions was odd.
std::vector<Pose> solve_in_frame(const PlaneNormals& normals, const PlanePoints& points,
                                 const Eigen::Matrix3d& R0, bool& lost) {
  std::vector<Pose> out;
  lost = false;
  // Centre and scale the points, rotate them by R0: P' = R0 (P - c) / s, then
  // n^T (R' P' + t') = 0 with R = R' R0 and t = s t' - R c.
  const Eigen::Vector3d c = points.rowwise().mean();
  const double s = std::sqrt((points.colwise() - c).squaredNorm() / 6);
  if (!(s > 0) || !std::isfinite(s)) return out;
  const PlanePoints P = R0 * ((points.colwise() - c) / s);
  Eigen::Matrix<double, 6, 9> A;
  Eigen::Matrix<double, 6, 3> B;
  for (int k = 0; k < 6; ++k) {
    const Eigen::Vector3d n = normals.col(k).normalized();
    B.row(k) = n.transpose();
    for (int col = 0; col < 3; ++col) A.row(k).segment<3>(3 * col) = P(col, k) * n.transpose();
  }
  // B = Q R (pivoted): the last three columns of Q span the left null space of B
  const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 6, 3>> qr(B);
  const auto& Rb = qr.matrixQR();
  if (!(std::abs(Rb(2, 2)) > 1e-10 * std::abs(Rb(0, 0)))) return out;
  const Eigen::Matrix<double, 6, 6> Q = qr.householderQ();
  const Eigen::Matrix<double, 3, 9> C = Q.rightCols<3>().transpose() * A;
  static const std::array<Eigen::Matrix4d, 9> forms = rotation_forms();
  std::array<Eigen::Matrix4d, 3> F;
  for (int i = 0; i < 3; ++i) {
    F[i].setZero();
    for (int e = 0; e < 9; ++e) F[i] += C(i, e) * forms[e];
    const double nf = F[i].norm();
    if (!(nf > 0)) return out;
    F[i] /= nf;
  }
  const std::vector<Eigen::Vector4d> qs = solve_quadrics(F);
  lost = qs.empty() || qs.size() % 2 == 1;
  for (const Eigen::Vector4d& q : qs) {
    const Eigen::Matrix3d Rp = rot(q);
    Eigen::Matrix<double, 9, 1> r;
    for (int col = 0; col < 3; ++col) r.segment<3>(3 * col) = Rp.col(col);
    const Eigen::Vector3d tp = -qr.solve(A * r);
    Pose p;
    p.R = Rp * R0;
    p.t = s * tp - p.R * c;
    bool dup = false;
    for (const Pose& o : out) dup = dup || ((o.R - p.R).norm() < 1e-9 && (o.t - p.t).norm() < 1e-9 * (1 + s));
    if (!dup && p.R.allFinite() && p.t.allFinite()) out.push_back(p);
  }
  return out;
}

}  // namespace

std::vector<Pose> solve_plane_constraints(const PlaneNormals& normals, const PlanePoints& points) {
  bool lost = false;
  std::vector<Pose> out = solve_in_frame(normals, points, frame_rotation(0), lost);
  if (!lost) return out;
  std::vector<Pose> again = solve_in_frame(normals, points, frame_rotation(1), lost);
  return again.size() > out.size() ? again : out;
}

}  // namespace sospnp::detail
