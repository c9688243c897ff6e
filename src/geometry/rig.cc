// Camera rigs: validation and pixels -> rays in the rig frame (conventions: sospnp/rig.h).
#include "sospnp/rig.h"

#include <Eigen/LU>
#include <cmath>
#include <string>

#include "sospnp/errors.h"

namespace sospnp {

void Rig::validate() const {
  if (cameras.empty()) throw InvalidInput("rig: needs at least one camera");
  if (cam_from_rig.size() != cameras.size())
    throw InvalidInput("cam_from_rig: expected " + std::to_string(cameras.size()) +
                       " poses (one per camera), got " + std::to_string(cam_from_rig.size()));
  for (size_t k = 0; k < cameras.size(); ++k) {
    const std::string name = "cam_from_rig[" + std::to_string(k) + "]";
    const Pose& p = cam_from_rig[k];
    if (!p.R.allFinite() || !p.t.allFinite()) throw InvalidInput(name + ": contains NaN or infinite values");
    if ((p.R.transpose() * p.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
        !(p.R.determinant() > 0))
      throw InvalidInput(name + ": R is not a rotation matrix");
    cameras[k].validate();
    if (cameras[k].is_bearing() != cameras[0].is_bearing())
      throw InvalidInput("cameras: mix 'bearing' cameras with pixel cameras in one rig is not supported");
  }
}

int Rig::observation_dim() const { return cameras.empty() ? 2 : cameras[0].observation_dim(); }

Eigen::Vector3d Rig::centre(int k) const { return -cam_from_rig[k].R.transpose() * cam_from_rig[k].t; }

void Rig::check_observations(const Eigen::Ref<const Eigen::MatrixXd>& observations,
                             const Eigen::Ref<const Eigen::VectorXi>& camera_index) const {
  if (observations.rows() != observation_dim())
    throw InvalidInput(observation_dim() == 2 ? "points2d: expected (n, 2) pixels"
                                              : "points2d: the bearing cameras take (n, 3) bearings");
  if (camera_index.size() != observations.cols())
    throw InvalidInput("camera_index: expected " + std::to_string(observations.cols()) +
                       " entries (one per observation), got " + std::to_string(camera_index.size()));
  for (Eigen::Index i = 0; i < camera_index.size(); ++i)
    if (camera_index[i] < 0 || camera_index[i] >= size())
      throw InvalidInput("camera_index: entry " + std::to_string(i) + " is " +
                         std::to_string(camera_index[i]) + ", expected 0.." + std::to_string(size() - 1));
  if (!observations.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
}

void Rig::rays(const Eigen::Ref<const Eigen::MatrixXd>& observations,
               const Eigen::Ref<const Eigen::VectorXi>& camera_index, Eigen::Matrix3Xd& origins,
               Eigen::Matrix3Xd& bearings) const {
  check_observations(observations, camera_index);
  const Eigen::Index n = observations.cols();
  origins.resize(3, n);
  bearings.resize(3, n);
  // Per camera: its observations through its model in one call, then into the rig frame.
  for (int k = 0; k < size(); ++k) {
    std::vector<Eigen::Index> idx;
    for (Eigen::Index i = 0; i < n; ++i)
      if (camera_index[i] == k) idx.push_back(i);
    if (idx.empty()) continue;
    Eigen::MatrixXd obs(observations.rows(), static_cast<Eigen::Index>(idx.size()));
    for (size_t j = 0; j < idx.size(); ++j) obs.col(j) = observations.col(idx[j]);
    const Eigen::Matrix3Xd U = cameras[k].to_bearings(obs);
    const Eigen::Matrix3d Rt = cam_from_rig[k].R.transpose();
    const Eigen::Vector3d c = centre(k);
    for (size_t j = 0; j < idx.size(); ++j) {
      origins.col(idx[j]) = c;
      bearings.col(idx[j]) = Rt * U.col(j);
    }
  }
}

}  // namespace sospnp
