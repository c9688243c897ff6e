// Camera models: pixels <-> unit bearings in the OpenCV camera frame (x right, y down, z
// forward).
//
//   "pinhole"  fx, fy, cx, cy [, skew]; no distortion:  u = fx x + skew y + cx,  v = fy y + cy
//   "opencv"   pinhole + OpenCV radial-tangential distortion of the normalised point (x, y):
//              coefficients (k1, k2, p1, p2), (k1, k2, p1, p2, k3) or
//              (k1, k2, p1, p2, k3, k4, k5, k6) (rational model), as cv::projectPoints;
//   "fisheye"  pinhole intrinsics + OpenCV's equidistant model (cv::fisheye), k1..k4:
//              theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8);
//   "bearing"  observations are the unit bearings themselves (any central camera).
//
// Pixel -> bearing inverts the distortion by damped Newton iterations (to ~1e-15 in normalised
// coordinates, residual checked), not by OpenCV's fixed-point scheme.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace sospnp {

// The one check of a pinhole camera matrix, used wherever a K enters (Camera::from_K, hence
// pixels_to_bearings, solve_pnp_pixels, the batch and the Python API): finite, upper-triangular
// ([[fx, skew, cx], [0, fy, cy], [0, 0, 1]] up to scale: K(2,0) = K(2,1) = K(1,0) = 0, K(2,2) != 0),
// positive focal lengths K(0,0) / K(2,2), K(1,1) / K(2,2), not singular. Throws InvalidInput
// whose message starts with `name`.
void check_camera_matrix(const Eigen::Matrix3d& K, const std::string& name = "K");

enum class CameraModel { kPinhole, kOpenCV, kFisheye, kBearing };

struct Camera {
  CameraModel model = CameraModel::kPinhole;
  double fx = 1.0, fy = 1.0, cx = 0.0, cy = 0.0, skew = 0.0;
  std::vector<double> dist;  // opencv: 4, 5 or 8 coefficients; fisheye: 4; otherwise empty

  // Builds and validates (throws InvalidInput with a message naming the parameter).
  static Camera make(const std::string& model, double fx, double fy, double cx, double cy, double skew = 0.0,
                     const std::vector<double>& dist = {});
  static Camera bearing();
  // Pinhole (dist empty) or opencv camera from a camera matrix K (check_camera_matrix), scaled so
  // that K(2,2) = 1.
  static Camera from_K(const Eigen::Matrix3d& K, const std::vector<double>& dist = {});

  void validate() const;
  std::string model_name() const;
  bool is_bearing() const { return model == CameraModel::kBearing; }
  // Dimension of an observation: 2 (pixels) or 3 (bearings).
  int observation_dim() const { return is_bearing() ? 3 : 2; }
  Eigen::Matrix3d K() const;

  // Distortion of a normalised image point (opencv), with its 2x2 Jacobian if J != nullptr.
  Eigen::Vector2d distort(const Eigen::Vector2d& xn, Eigen::Matrix2d* J = nullptr) const;
  // Inverse of distort by damped Newton (opencv). ok (optional) false if it did not converge.
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd, bool* ok = nullptr) const;

  // One pixel to a unit bearing (pixel cameras). NaN bearing if the inversion fails.
  Eigen::Vector3d pixel_to_bearing(const Eigen::Vector2d& px) const;
  // 2 x n pixels (or 3 x n bearings for the bearing model) to 3 x n unit bearings.
  Eigen::Matrix3Xd to_bearings(const Eigen::Ref<const Eigen::MatrixXd>& obs) const;

  // Projection of a camera-frame point to a pixel, with the 2x3 Jacobian d pixel / d X_cam.
  // Pinhole/opencv: points with z <= 0 give NaN. Fisheye: any direction but the optical
  // axis backwards. Not for the bearing model.
  Eigen::Vector2d project(const Eigen::Vector3d& Xc, Eigen::Matrix<double, 2, 3>* J = nullptr) const;
  // 3 x n camera points to 2 x n pixels (3 x n unit vectors for the bearing model).
  Eigen::MatrixXd project_all(const Eigen::Ref<const Eigen::Matrix3Xd>& Xc) const;
};

}  // namespace sospnp
