// The residual blocks of lines for the one LM (estimation/lm.h), as PoseLib's point-line bundle:
// per 3D line j (points P_j1, P_j2) observed as an image line l_j, the 2-vector
//
//   r_j = (d(project(R P_j1 + t), l_j), d(project(R P_j2 + t), l_j)),
//
// d the signed distance in pixels of a projected point to the observed line through the two end
// pixels of the image segment (any sub-segment of the projection); for the bearing camera the
// sine of the angle of normalize(R P + t) to the interpretation plane, l_j its unit normal.
// Valid domain: both points in the camera's (Camera::in_domain). PointLineBlock chains the
// points' ProjectionBlock and the lines: items [0, n) points, [n, n + m) lines.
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

class LineBlock {
 public:
  LineBlock(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d, const Eigen::Matrix3Xd& image_lines,
            const Camera& camera, const Eigen::Ref<const Eigen::VectorXd>& weights)
      : L_(lines3d), l_(image_lines), cam_(camera), w_(weights) {}

  Eigen::Index size() const { return l_.cols(); }
  double weight(Eigen::Index i) const { return w_.size() ? w_[i] : 1.0; }
  void evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, double* r,
                double* J, unsigned char* in) const;

 private:
  Eigen::Ref<const Eigen::Matrix3Xd> L_;
  const Eigen::Matrix3Xd& l_;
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
