// LM for points and lines (estimation/line_refine.h, docs/lines.md): the lines' residual block
// and the front doors refine_pnpl_lm, pnpl_covariance and pnpl_reprojection_rms (sospnp/pnpl.h)
// on the one LM of estimation/lm.h, the points through its ProjectionBlock.
#include "estimation/line_refine.h"

#include <cmath>
#include <string>

#include "sospnp/errors.h"
#include "sospnp/pnpl.h"

namespace sospnp {
namespace lm {

bool image_line(const Eigen::Ref<const Eigen::VectorXd>& a, const Eigen::Ref<const Eigen::VectorXd>& b,
                bool bearing, Eigen::Vector3d& l) {
  if (!a.allFinite() || !b.allFinite()) return false;
  if (bearing) {
    const Eigen::Vector3d c = a.head<3>().normalized().cross(b.head<3>().normalized());
    if (!(c.norm() > 1e-12)) return false;  // sin of the angle between the two bearings
    l = c.normalized();
    return true;
  }
  const Eigen::Vector2d d = b.head<2>() - a.head<2>();
  if (!(d.norm() > 1e-12 * (1 + a.head<2>().norm()))) return false;
  const Eigen::Vector2d n(-d[1] / d.norm(), d[0] / d.norm());
  l << n, -n.dot(a.head<2>());
  return true;
}

Eigen::Matrix3Xd image_lines(const Eigen::Ref<const Eigen::MatrixXd>& obs, const Camera& camera) {
  const Eigen::Index m = obs.cols() / 2;
  Eigen::Matrix3Xd l(3, m);
  for (Eigen::Index j = 0; j < m; ++j) {
    Eigen::Vector3d lj;
    if (!image_line(obs.col(2 * j), obs.col(2 * j + 1), camera.is_bearing(), lj))
      throw InvalidInput("lines2d: segment " + std::to_string(j) + " has two equal ends");
    l.col(j) = lj;
  }
  return l;
}

LineEnds line_ends(const Eigen::Ref<const Eigen::MatrixXd>& obs, const Camera& camera) {
  image_lines(obs, camera);  // the check of the segments (two distinct ends each)
  const Eigen::Index k = obs.cols();
  LineEnds e{Eigen::Matrix3Xd(3, k), Eigen::Matrix<double, 4, Eigen::Dynamic>(4, k),
             std::vector<unsigned char>(static_cast<size_t>(k), 0)};
  if (k == 0) return e;
  const Eigen::Matrix3Xd b = camera.to_bearings(obs);
  for (Eigen::Index i = 0; i < k; ++i) {
    const Eigen::Vector3d bi = b.col(i);
    e.G.col(i).setZero();
    if (camera.is_bearing()) {
      e.u.col(i) = bi.normalized();
      e.ok[i] = e.u.col(i).allFinite();
      continue;
    }
    if (!(bi.allFinite() && bi[2] > 1e-12 * bi.norm())) continue;
    const Eigen::Vector3d u = bi / bi[2];
    double px[2], Jp[6];
    unsigned char in = 0;
    camera.project_many(u.data(), 1, px, Jp, &in);
    const Eigen::Matrix2d J2 =
        Eigen::Map<const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(Jp).leftCols<2>();
    const Eigen::Matrix2d G = J2.inverse().transpose();
    e.u.col(i) = u;
    Eigen::Map<Eigen::Matrix2d>(e.G.col(i).data()) = G;
    e.ok[i] = in && std::abs(J2.determinant()) > 0 && G.allFinite();
  }
  return e;
}

// One line's two residuals (the header's d) and, with c, their gradients with respect to l.
// False when the projected line is degenerate (l = 0: the line through the camera centre).
static bool line_residuals(const Eigen::Vector3d& l, const LineEnds& ends, Eigen::Index e0, bool bearing,
                           double res[2], Eigen::Vector3d c[2]) {
  for (int s = 0; s < 2; ++s) {
    const Eigen::Index e = e0 + s;
    const Eigen::Vector3d u = ends.u.col(e);
    Eigen::Vector3d dD;  // d D / d l
    double D;
    if (bearing) {
      D = l.norm();
      dD = l / D;
    } else {
      const Eigen::Map<const Eigen::Matrix2d> G(ends.G.col(e).data());
      const Eigen::Vector2d gl = G * l.head<2>();
      D = gl.norm();
      dD << G.transpose() * gl / D, 0.0;
    }
    res[s] = l.dot(u) / D;
    c[s] = (u - res[s] * dD) / D;
    if (!(D > 0) || !std::isfinite(res[s]) || !c[s].allFinite()) return false;
  }
  return true;
}

void LineBlock::evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                         double* J, unsigned char* in) const {
  const bool bearing = cam_.is_bearing();
  for (int j = 0; j < m; ++j) {
    const Eigen::Index e0 = 2 * (b + j);
    const Eigen::Vector3d RX1 = R * L_.col(e0), RX2 = R * L_.col(e0 + 1);
    const Eigen::Vector3d Z1 = RX1 + t, Z2 = RX2 + t;
    double res[2];
    Eigen::Vector3d c[2];
    in[j] = e_.ok[e0] && e_.ok[e0 + 1] && cam_.in_domain(Z1) && cam_.in_domain(Z2) &&
            line_residuals(Z1.cross(Z2), e_, e0, bearing, res, c);
    if (!in[j]) continue;
    for (int s = 0; s < 2; ++s) {
      r[2 * j + s] = res[s];
      if (!J) continue;
      // l = Z1 x Z2: d r / d Z1 = (Z2 x c)^T, d r / d Z2 = (c x Z1)^T; dZ = -[R P]x dw + dt
      const Eigen::RowVector3d g1 = Z2.cross(c[s]).transpose(), g2 = c[s].cross(Z1).transpose();
      const Eigen::RowVector3d gw = -g1 * skew(RX1) - g2 * skew(RX2), gt = g1 + g2;
      double* Jj = J + 12 * j;  // column-major 2x6: (s, a) at 2a + s
      for (int a = 0; a < 3; ++a) {
        Jj[2 * a + s] = gw[a];
        Jj[2 * (a + 3) + s] = gt[a];
      }
    }
  }
}

}  // namespace lm

namespace {

using Cols = Eigen::Ref<const Eigen::Matrix3Xd>;
using Obs = Eigen::Ref<const Eigen::MatrixXd>;
using Vec = Eigen::Ref<const Eigen::VectorXd>;

// The arrays' counts and values and the weights (throws InvalidInput naming the argument).
void check_refine_input(const Cols& X, const Obs& obs, const Cols& L, const Obs& lobs, const Camera& cam,
                        const Vec& w, const Vec& v) {
  const Eigen::Index d = cam.observation_dim();
  if (obs.cols() != X.cols() || (X.cols() > 0 && obs.rows() != d))
    throw InvalidInput("points2d: expected " + std::to_string(X.cols()) + " observations of dimension " +
                       std::to_string(d));
  if (L.cols() % 2 != 0) throw InvalidInput("lines3d: expected two points per line");
  if (lobs.cols() != L.cols() || (L.cols() > 0 && lobs.rows() != d))
    throw InvalidInput("lines2d: expected " + std::to_string(L.cols() / 2) +
                       " segments of two ends of dimension " + std::to_string(d));
  if (!X.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  if (!L.allFinite()) throw InvalidInput("lines3d: contains NaN or infinite values");
  if (!obs.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
  if (!lobs.allFinite()) throw InvalidInput("lines2d: contains NaN or infinite values");
  lm::check_weights(w, X.cols());
  if (v.size() != 0 && v.size() != L.cols() / 2)
    throw InvalidInput("line_weights: expected " + std::to_string(L.cols() / 2) + " entries (one per line)");
  if (v.size() && (!v.allFinite() || (v.array() < 0).any()))
    throw InvalidInput("line_weights: must be finite and >= 0");
}

// The checked input as the one LM's point-and-line block, handed to f (the blocks refer to
// the segment ends made here, so they live only for the call).
template <class F>
auto with_point_line_block(const Cols& points3d, const Obs& observations, const Cols& lines3d,
                           const Obs& line_observations, const Camera& camera, const Vec& weights,
                           const Vec& line_weights, F&& f) {
  check_refine_input(points3d, observations, lines3d, line_observations, camera, weights, line_weights);
  const lm::LineEnds ends = lm::line_ends(line_observations, camera);
  const lm::ProjectionBlock pb(points3d, observations, &camera, nullptr, nullptr, weights);
  const lm::LineBlock lb(lines3d, ends, camera, line_weights);
  return f(lm::PointLineBlock(pb, lb));
}

}  // namespace

RefineResult refine_pnpl_lm(const Cols& points3d, const Obs& observations, const Cols& lines3d,
                            const Obs& line_observations, const Camera& camera, const Eigen::Matrix3d& R0,
                            const Eigen::Vector3d& t0, const RefineOptions& options, const Vec& weights,
                            const Vec& line_weights) {
  return with_point_line_block(points3d, observations, lines3d, line_observations, camera, weights,
                               line_weights, [&](const lm::PointLineBlock& b) {
                                 std::vector<unsigned char> masks(2 * b.size());
                                 return lm::refine(b, R0, t0, options, masks.data(), masks.data() + b.size());
                               });
}

Eigen::Matrix<double, 6, 6> pnpl_covariance(const Cols& points3d, const Obs& observations,
                                            const Cols& lines3d, const Obs& line_observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma, const Vec& weights,
                                            const Vec& line_weights) {
  return with_point_line_block(points3d, observations, lines3d, line_observations, camera, weights,
                               line_weights, [&](const lm::PointLineBlock& b) {
                                 std::vector<unsigned char> mask(b.size());
                                 return lm::covariance(b, R, t, sigma, mask.data());
                               });
}

}  // namespace sospnp
