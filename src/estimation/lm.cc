// The residual block of points seen through a camera or the cameras of a rig (lm.h): camera-frame
// points of a chunk, projected per run of one camera with its model set up once
// (Camera::project_many), then the 2x6 Jacobians J_proj R_k [-[R X]x, I].
#include "estimation/lm.h"

namespace sospnp {
namespace lm {

namespace {

// Orthonormal basis (3x2) of the plane orthogonal to the unit vector u.
Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& u) {
  Eigen::Vector3d a = std::abs(u[0]) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  a = (a - u.dot(a) * u).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B << a, u.cross(a);
  return B;
}

}  // namespace

// One pixel camera (the common call): the loops below without the rig and bearing branches, the
// 2x6 Jacobian [-J_proj [R X]x, J_proj] written entry by entry (rows (R X) x J_proj row, J_proj row).
void ProjectionBlock::evaluate_pixels(Eigen::Index b, int m, const Eigen::Matrix3d& R,
                                      const Eigen::Vector3d& t, double* r, double* J,
                                      unsigned char* in) const {
  double P[3 * kChunk], RX[3 * kChunk], px[2 * kChunk], Jp[6 * kChunk];
  for (int j = 0; j < m; ++j) {
    const Eigen::Vector3d rx = R * X_.col(b + j);
    Eigen::Map<Eigen::Vector3d>(RX + 3 * j) = rx;
    Eigen::Map<Eigen::Vector3d>(P + 3 * j) = rx + t;
  }
  cams_[0].project_many(P, m, px, J ? Jp : nullptr, in);
  for (int j = 0; j < m; ++j) {
    if (!in[j]) continue;
    const double r0 = px[2 * j] - obs_(0, b + j), r1 = px[2 * j + 1] - obs_(1, b + j);
    r[2 * j] = r0;
    r[2 * j + 1] = r1;
    if (!std::isfinite(r0) || !std::isfinite(r1)) {
      in[j] = 0;
      continue;
    }
    if (!J) continue;
    const double* u = Jp + 6 * j;  // row-major 2x3: rows u, u + 3
    bool finite = true;
    for (int k = 0; k < 6; ++k) finite = finite && std::isfinite(u[k]);
    if (!finite) {
      in[j] = 0;
      continue;
    }
    const double p0 = RX[3 * j], p1 = RX[3 * j + 1], p2 = RX[3 * j + 2];
    double* Jj = J + 12 * j;  // column-major 2x6
    for (int row = 0; row < 2; ++row) {
      const double* v = u + 3 * row;
      Jj[row] = v[2] * p1 - v[1] * p2;  // (p x v)_0 = (-v [p]x)_0
      Jj[2 + row] = v[0] * p2 - v[2] * p0;
      Jj[4 + row] = v[1] * p0 - v[0] * p1;
      Jj[6 + row] = v[0];
      Jj[8 + row] = v[1];
      Jj[10 + row] = v[2];
    }
  }
}

void ProjectionBlock::evaluate(Eigen::Index b, int m, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                               double* r, double* J, unsigned char* in) const {
  if (!index_ && !cams_[0].is_bearing()) return evaluate_pixels(b, m, R, t, r, J, in);
  double P[3 * kChunk], RX[3 * kChunk], px[2 * kChunk], Jp[6 * kChunk];
  for (int j = 0; j < m; ++j) {
    const Eigen::Vector3d rx = R * X_.col(b + j);
    Eigen::Map<Eigen::Vector3d>(RX + 3 * j) = rx;
    Eigen::Map<Eigen::Vector3d> p(P + 3 * j);
    p = rx + t;
    if (index_) {
      const Pose& ck = poses_[index_[b + j]];
      p = ck.R * p + ck.t;
    }
  }
  for (int j = 0; j < m;) {  // runs of one camera
    const int k = index_ ? index_[b + j] : 0;
    int e = index_ ? j + 1 : m;  // one camera: the whole chunk
    while (e < m && index_[b + e] == k) ++e;
    const Camera& cam = cams_[k];
    if (cam.is_bearing()) {
      for (int i = j; i < e; ++i) {
        const Eigen::Vector3d u = obs_.col(b + i).normalized();
        const Eigen::Map<const Eigen::Vector3d> Pi(P + 3 * i);
        const double nrm = Pi.norm();
        in[i] = nrm > 0 && Pi.dot(u) > 0;
        if (!in[i]) continue;
        const Eigen::Matrix<double, 3, 2> B = tangent_basis(u);
        const Eigen::Vector3d p = Pi / nrm;
        // residual straight into px (the subtraction below uses a zero observation)
        Eigen::Map<Eigen::Vector2d>(px + 2 * i) = B.transpose() * p;
        if (J) {
          const Eigen::Matrix<double, 2, 3> Jb =
              B.transpose() * (Eigen::Matrix3d::Identity() - p * p.transpose()) / nrm;
          Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(Jp + 6 * i) = Jb;
        }
      }
    } else {
      cam.project_many(P + 3 * j, e - j, px + 2 * j, J ? Jp + 6 * j : nullptr, in + j);
    }
    j = e;
  }
  for (int j = 0; j < m; ++j) {
    if (!in[j]) continue;
    const int k = index_ ? index_[b + j] : 0;
    Eigen::Map<Eigen::Vector2d> rj(r + 2 * j);
    if (cams_[k].is_bearing())
      rj = Eigen::Map<const Eigen::Vector2d>(px + 2 * j);
    else
      rj = Eigen::Map<const Eigen::Vector2d>(px + 2 * j) - obs_.col(b + j);
    if (!rj.allFinite()) {
      in[j] = 0;
      continue;
    }
    if (!J) continue;
    Eigen::Matrix<double, 2, 3> Jc =
        Eigen::Map<const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>>(Jp + 6 * j);
    if (index_) Jc = Jc * poses_[k].R;  // d P / d (R X + t) = R_k
    if (!Jc.allFinite()) {
      in[j] = 0;
      continue;
    }
    Eigen::Map<Eigen::Matrix<double, 2, 6>> Jj(J + 12 * j);
    Jj.leftCols<3>() = -Jc * skew(Eigen::Map<const Eigen::Vector3d>(RX + 3 * j));
    Jj.rightCols<3>() = Jc;
  }
}

}  // namespace lm
}  // namespace sospnp
