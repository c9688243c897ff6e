// The residual blocks of lines for the one LM (estimation/lm.h), PoseLib's point-line bundle's
// residual (its LineJacobianAccumulator): per 3D line j (points P_j1, P_j2) observed as an image
// segment with ends x_j1, x_j2, the 2-vector
//
//   r_j = (d(x_j1, l_j), d(x_j2, l_j)),   l_j = (R P_j1 + t) x (R P_j2 + t),
//
// d the distance in pixels of an observed end to the projected 3D line l_j (the normal of its
// plane through the camera centre): with u the end's undistorted point on the plane z = 1 and
// G = (d pixel / d (x, y))^-T there, d = (l . u) / |G l_xy|, exact for a pinhole camera and to
// first order under distortion; for the bearing camera the sine of the angle of the observed
// end bearing to the plane, (l . u) / |l| with u the unit bearing. The noise of a detection is
// in its end pixels, so this is the maximum-likelihood residual of their normal components (the
// distances of the projected 3D ends to the observed line, which this file used before, grow
// with the ends' distance beyond the segment and weigh short segments wrongly: docs/lines.md).
// Valid domain: both 3D points in the camera's (Camera::in_domain) and both observed ends
// undistorted in front of the camera (z > 0; any for the bearing camera). PointLineBlock
// chains the points' ProjectionBlock and the lines: items [0, n) points, [n, n + m) lines.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "estimation/lm.h"
#include "sospnp/camera.h"

namespace sospnp::lm {

// The observed image line through two end observations a, b (pixels, or bearings for the
// bearing camera) into l; false (l unset) when they coincide (or are not finite).
bool image_line(const Eigen::Ref<const Eigen::VectorXd>& a, const Eigen::Ref<const Eigen::VectorXd>& b,
                bool bearing, Eigen::Vector3d& l);

// The observed image lines (3 x m): pixel cameras (n_x, n_y, c) with unit n, n . x + c the signed
// distance of pixel x; the bearing camera the unit plane normal. line_obs: d x 2m end pixels (or
// bearings). Throws InvalidInput naming lines2d when a segment's two ends coincide.
Eigen::Matrix3Xd image_lines(const Eigen::Ref<const Eigen::MatrixXd>& line_obs, const Camera& camera);

// The observed segment ends, fixed during the LM: per end e (2m of them, line j's at 2j, 2j + 1)
// u.col(e) (the undistorted point on z = 1, or the unit bearing for the bearing camera), G.col(e)
// (pixel cameras: the 2x2 G of the header, column-major) and ok[e] (u and G finite, z > 0).
struct LineEnds {
  Eigen::Matrix3Xd u;
  Eigen::Matrix<double, 4, Eigen::Dynamic> G;
  std::vector<unsigned char> ok;
};

// The ends of line_obs (d x 2m end pixels, or bearings) through the camera. Throws InvalidInput
// naming lines2d when a segment's two ends coincide (image_lines).
LineEnds line_ends(const Eigen::Ref<const Eigen::MatrixXd>& line_obs, const Camera& camera);

class LineBlock {
 public:
  LineBlock(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d, const LineEnds& ends, const Camera& camera,
            const Eigen::Ref<const Eigen::VectorXd>& weights)
      : L_(lines3d), e_(ends), cam_(camera), w_(weights) {}

  Eigen::Index size() const { return L_.cols() / 2; }
  double weight(Eigen::Index i) const { return w_.size() ? w_[i] : 1.0; }
  void evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                double* J, unsigned char* in) const;

 private:
  Eigen::Ref<const Eigen::Matrix3Xd> L_;
  const LineEnds& e_;
  const Camera& cam_;
  Eigen::Ref<const Eigen::VectorXd> w_;
};

class PointLineBlock {
 public:
  PointLineBlock(const ProjectionBlock& points, const LineBlock& lines) : p_(points), l_(lines) {}
  Eigen::Index size() const { return p_.size() + l_.size(); }
  double weight(Eigen::Index i) const { return i < p_.size() ? p_.weight(i) : l_.weight(i - p_.size()); }
  void evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                double* J, unsigned char* in) const {
    const Eigen::Index n = p_.size();
    const int mp = b < n ? static_cast<int>(std::min<Eigen::Index>(m, n - b)) : 0;
    if (mp > 0) p_.evaluate(b, mp, R, t, r, J, in);
    if (mp < m) l_.evaluate(b + mp - n, m - mp, R, t, r + 2 * mp, J ? J + 12 * mp : nullptr, in + mp);
  }

 private:
  const ProjectionBlock& p_;
  const LineBlock& l_;
};

}  // namespace sospnp::lm
