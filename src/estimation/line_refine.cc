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

void LineBlock::evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                         double* J, unsigned char* in) const {
  constexpr int kEnds = 2 * kChunk;
  double P[3 * kEnds], RX[3 * kEnds], px[2 * kEnds], Jp[6 * kEnds];
  unsigned char ok[kEnds];
  const int k = 2 * m;
  for (int e = 0; e < k; ++e) {
    const Eigen::Vector3d rx = R * L_.col(2 * b + e);
    Eigen::Map<Eigen::Vector3d>(RX + 3 * e) = rx;
    Eigen::Map<Eigen::Vector3d>(P + 3 * e) = rx + t;
  }
  const bool bearing = cam_.is_bearing();
  if (!bearing) cam_.project_many(P, k, px, J ? Jp : nullptr, ok);
  for (int j = 0; j < m; ++j) {
    const Eigen::Vector3d l = l_.col(b + j);
    in[j] = 1;
    for (int s = 0; s < 2; ++s) {
      const int e = 2 * j + s;
      const Eigen::Map<const Eigen::Vector3d> Pe(P + 3 * e);
      Eigen::RowVector3d g;  // d r / d P
      double res;
      if (bearing) {
        const double nrm = Pe.norm();
        if (!(nrm > 0)) {
          in[j] = 0;
          break;
        }
        const Eigen::Vector3d p = Pe / nrm;
        res = l.dot(p);
        g = (l - res * p).transpose() / nrm;  // l^T (I - p p^T) / |P|
      } else {
        if (!ok[e]) {
          in[j] = 0;
          break;
        }
        res = l.head<2>().dot(Eigen::Map<const Eigen::Vector2d>(px + 2 * e)) + l[2];
        if (J)
          g = l.head<2>().transpose() *
              Eigen::Map<const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(Jp + 6 * e);
      }
      if (!std::isfinite(res) || (J && !g.allFinite())) {
        in[j] = 0;
        break;
      }
      r[2 * j + s] = res;
      if (!J) continue;
      double* Jj = J + 12 * j;  // column-major 2x6: (s, a) at 2a + s
      const Eigen::RowVector3d gw = -g * skew(Eigen::Map<const Eigen::Vector3d>(RX + 3 * e));
      for (int a = 0; a < 3; ++a) {
        Jj[2 * a + s] = gw[a];
        Jj[2 * (a + 3) + s] = g[a];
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
// the image lines made here, so they live only for the call).
template <class F>
auto with_point_line_block(const Cols& points3d, const Obs& observations, const Cols& lines3d,
                           const Obs& line_observations, const Camera& camera, const Vec& weights,
                           const Vec& line_weights, F&& f) {
  check_refine_input(points3d, observations, lines3d, line_observations, camera, weights, line_weights);
  const Eigen::Matrix3Xd l = lm::image_lines(line_observations, camera);
  const lm::ProjectionBlock pb(points3d, observations, &camera, nullptr, nullptr, weights);
  const lm::LineBlock lb(lines3d, l, camera, line_weights);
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
