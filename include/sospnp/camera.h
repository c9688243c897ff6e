// Camera models: pixels <-> unit bearings in the OpenCV camera frame (x right, y down, z
// forward).
//
//   "pinhole"  fx, fy, cx, cy [, skew]; no distortion:  u = fx x + skew y + cx,  v = fy y + cy
//   "opencv"   pinhole + OpenCV's distortion of the normalised point (x, y) = (X/Z, Y/Z), as
//              cv::projectPoints, dist = (k1, k2, p1, p2 [, k3 [, k4, k5, k6 [, s1, s2, s3, s4
//              [, tauX, tauY]]]]) (4, 5, 8, 12 or 14 coefficients):
//                r2 = x^2 + y^2,  radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
//                x' = x radial + 2 p1 x y + p2 (r2 + 2 x^2) + s1 r2 + s2 r2^2
//                y' = y radial + p1 (r2 + 2 y^2) + 2 p2 x y + s3 r2 + s4 r2^2
//              then the tilted-sensor homography of (tauX, tauY) (cv::computeTiltProjectionMatrix);
//   "fisheye"  pinhole intrinsics + OpenCV's equidistant model (cv::fisheye), k1..k4, of the
//              angle theta between the ray and the optical axis (fields of view beyond 180 deg):
//                theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8);
//   "thin_prism_fisheye"  COLMAP's THIN_PRISM_FISHEYE: dist = (k1, k2, p1, p2, k3, k4, sx1, sy1)
//              applied as above (polynomial radial 1 + k1 t2 + .. + k4 t2^4, no denominator) to the
//              equidistant point (x, y) theta / r, t2 = theta^2;
//   "fov"      COLMAP's FOV, dist = (omega): r_d = atan(2 r tan(omega / 2)) / omega of the
//              pinhole radius r (COLMAP's series for small omega or r);
//   "division" COLMAP's (SIMPLE_)DIVISION, dist = (k): the pinhole point x = x_d / (1 + k |x_d|^2)
//              (rays beyond 90 degrees where 1 + k |x_d|^2 <= 0 have no pinhole point: NaN);
//   "eucm"     COLMAP's EUCM, dist = (alpha, beta): m = X / (alpha sqrt(beta (X^2 + Y^2) + Z^2)
//              + (1 - alpha) Z), alpha in [0, 1], beta > 0;
//   "rad_tan_thin_prism_fisheye"  COLMAP's RAD_TAN_THIN_PRISM_FISHEYE, dist = (k0..k5, p0, p1,
//              s0..s3): of the equidistant point e (|e| = theta), u = e (1 + k0 theta^2 + .. +
//              k5 theta^12), then u + tangential (p0 as OpenCV's p2, p1 as p1) + thin prism;
//   "bearing"  observations are the unit bearings themselves (any central camera).
// The last four are scalar code (closed-form inverses, rad_tan: damped Newton; Jacobians by
// central differences), not the vectorised inversion below.
// COLMAP's models map onto these (Camera::from_colmap).
//
// Pixel -> bearing (to_bearings) inverts the distortion in chunks of points, vectorised (AVX-512,
// AVX2 or portable copies, chosen at run time, all with the same bits): from a first-order start,
// Halley steps on the radius (radial-only models) or Newton steps in 2-D (the others) until every
// point of the chunk passes a check (|distort(x) - x_d| <= 1e-15 |(x_d, 1)| on the camera's
// branch), each point keeping its first iterate that passes (so its bits do not depend on the
// other points of the chunk; at most 6 Halley / 8 Newton steps); points that fail it take a
// robust path (radial-only models: a safeguarded Newton on [0, r_fold]; others: the damped Newton
// of undistort()). A point without an inverse (radial-only models: r_d beyond r_d(r_fold),
// r_fold the first zero of dr_d/dr or of the rational denominator; elsewhere det J <= 0 or a
// non-positive radial factor; theta > pi) gives a NaN bearing.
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

enum class CameraModel {
  kPinhole,
  kOpenCV,
  kFisheye,
  kBearing,
  kThinPrismFisheye,
  kFov,
  kDivision,
  kEucm,
  kRadTanThinPrismFisheye
};

struct Camera {
  CameraModel model = CameraModel::kPinhole;
  double fx = 1.0, fy = 1.0, cx = 0.0, cy = 0.0, skew = 0.0;
  // opencv: 4, 5, 8, 12 or 14 coefficients; fisheye: 4; thin_prism_fisheye: 8; fov, division: 1;
  // eucm: 2; rad_tan_thin_prism_fisheye: 12; otherwise empty
  std::vector<double> dist;

  // Builds and validates (throws InvalidInput with a message naming the parameter).
  static Camera make(const std::string& model, double fx, double fy, double cx, double cy, double skew = 0.0,
                     const std::vector<double>& dist = {});
  static Camera bearing();
  // Pinhole (dist empty) or opencv camera from a camera matrix K (check_camera_matrix), scaled so
  // that K(2,2) = 1.
  static Camera from_K(const Eigen::Matrix3d& K, const std::vector<double>& dist = {});
  // A COLMAP camera model (its name, as in cameras.txt) and its parameter vector, e.g.
  // ("SIMPLE_RADIAL", {f, cx, cy, k}); width and height must be positive. SIMPLE_PINHOLE,
  // PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV -> pinhole/opencv; OPENCV_FISHEYE,
  // SIMPLE_RADIAL_FISHEYE, RADIAL_FISHEYE -> fisheye; THIN_PRISM_FISHEYE -> thin_prism_fisheye;
  // FOV -> fov; SIMPLE_DIVISION, DIVISION -> division; EUCM -> eucm;
  // RAD_TAN_THIN_PRISM_FISHEYE -> rad_tan_thin_prism_fisheye.
  // Anything else throws InvalidInput naming the model.
  static Camera from_colmap(const std::string& model, int width, int height,
                            const std::vector<double>& params);

  void validate() const;
  std::string model_name() const;
  bool is_bearing() const { return model == CameraModel::kBearing; }
  // Dimension of an observation: 2 (pixels) or 3 (bearings).
  int observation_dim() const { return is_bearing() ? 3 : 2; }
  Eigen::Matrix3d K() const;

  // The model's distortion of a point in its undistorted normalised coordinates (opencv:
  // (X/Z, Y/Z); fisheye models: the equidistant point (X, Y) theta / |(X, Y)|) to normalised
  // distorted coordinates, with the 2x2 Jacobian if J != nullptr. Identity for pinhole.
  Eigen::Vector2d distort(const Eigen::Vector2d& xn, Eigen::Matrix2d* J = nullptr) const;
  // Inverse of distort (robust, slow): radial-only models a safeguarded Newton on the camera's
  // branch [0, r_fold), the others damped Newton. ok (optional) false if there is no inverse on
  // the branch, it did not converge, det J <= 0 or the radial factor is not positive.
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd, bool* ok = nullptr) const;

  // One pixel to a unit bearing (pixel cameras). NaN bearing if the inversion fails.
  Eigen::Vector3d pixel_to_bearing(const Eigen::Vector2d& px) const;
  // 2 x n pixels (or 3 x n bearings for the bearing model) to 3 x n unit bearings (the fast
  // chunked path; pixel_to_bearing is the same path for one point: the same bits).
  Eigen::Matrix3Xd to_bearings(const Eigen::Ref<const Eigen::MatrixXd>& obs) const;
  // The same into out (3n doubles, column-major: bearing i at out[3i..3i+2]); the same checks.
  void to_bearings(const Eigen::Ref<const Eigen::MatrixXd>& obs, double* out) const;
  // n pixels (px: 2n doubles, x0 y0 x1 y1 ...) to n unit bearings (out: 3n doubles); the
  // allocation-free core of to_bearings. Pixels must be finite.
  void pixels_to_bearings(const double* px, Eigen::Index n, double* out) const;

  // Projection of a camera-frame point to a pixel, with the 2x3 Jacobian d pixel / d X_cam.
  // Pinhole/opencv: points with z <= 0 give NaN. Fisheye models: any direction but the optical
  // axis backwards. Not for the bearing model.
  Eigen::Vector2d project(const Eigen::Vector3d& Xc, Eigen::Matrix<double, 2, 3>* J = nullptr) const;
  // The model's valid domain (docs/refinement.md, "Valid domains"): the camera-frame points whose
  // projection is an observation the model makes and inverts. pinhole: z > 0; opencv: z > 0 and
  // the normalised radius |(x/z, y/z)| below r_fold, the first fold of its radial factor (where
  // r_d stops increasing or the rational denominator vanishes; to_bearings inverts only that
  // branch); fisheye models: z > 0 and theta below the fold of theta_d (the front hemisphere,
  // as PoseLib: project() maps directions beyond 90 deg too, but LM and RANSAC scoring use only
  // this domain); fov, division, eucm, rad_tan_thin_prism_fisheye: z > 0 where the model has an
  // image; bearing: any non-zero point. Non-finite points are outside.
  bool in_domain(const Eigen::Vector3d& Xc) const;
  // project() of n camera-frame points (Xc: 3n doubles, point i at Xc[3i..3i+2]) into px (2n
  // doubles) and, if J != nullptr, the 2x3 Jacobians (6n doubles, each row-major); ok (n bytes,
  // optional): in_domain of each point. Points outside the domain give NaN pixels and Jacobians.
  // The model is set up once for all n points (project() sets it up per call). Pixel models only.
  void project_many(const double* Xc, Eigen::Index n, double* px, double* J, unsigned char* ok) const;
  // 3 x n camera points to 2 x n pixels (3 x n unit vectors for the bearing model).
  Eigen::MatrixXd project_all(const Eigen::Ref<const Eigen::Matrix3Xd>& Xc) const;
};

}  // namespace sospnp
