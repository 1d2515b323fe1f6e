// Rigid3d: a rigid transform target_from_source, x_target = R * x_source + t.
//
// Names say the frames: `cam_from_world` maps world points into the camera. Quaternions are
// written and read in the order (w, x, y, z), as in 3DRMS `_cam.txt` files.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

namespace geosem {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // unit quaternion
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t) : rotation(q), translation(t) {}

  // From (w, x, y, z) and t. Throws geosem::Error naming `where` unless |q| is within `tol` of 1
  // (the quaternion is then normalised exactly) and all numbers are finite.
  static Rigid3d FromWxyz(double qw, double qx, double qy, double qz, const Eigen::Vector3d& t,
                          const std::string& where, double tol = 1e-3);
  // From a 3x3 rotation (must be orthonormal with det +1 within `tol`) and t.
  static Rigid3d FromMatrix(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::string& where,
                            double tol = 1e-4);
  // From a 4x4 homogeneous matrix whose last row must be (0 0 0 1).
  static Rigid3d FromMatrix4(const Eigen::Matrix4d& T, const std::string& where, double tol = 1e-4);

  Eigen::Matrix3d R() const { return rotation.toRotationMatrix(); }
  Eigen::Matrix4d Matrix4() const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Rigid3d operator*(const Rigid3d& o) const {
    return Rigid3d(rotation * o.rotation, rotation * o.translation + translation);
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond qi = rotation.conjugate();
    return Rigid3d(qi, -(qi * translation));
  }
};

// Camera centre in world coordinates for a cam_from_world pose.
inline Eigen::Vector3d CameraCenterInWorld(const Rigid3d& cam_from_world) {
  return cam_from_world.Inverse().translation;
}

// What is wrong with a stereo pair's relative pose, or "" when it is a usable pair. The right
// camera's centre, in the left camera's frame (x right, y down, z forward), must be away from the
// left centre, beside it rather than in front of or behind it (|z| < |(x, y)|), and horizontal
// (|x| > |y|): what rectification and stereo matching need. The one rule for `check`,
// Sequence::LoadStereo and stereo/rectify.
std::string StereoBaselineProblem(const Rigid3d& left_cam_from_world, const Rigid3d& right_cam_from_world);

// A cam_from_world pose for a camera at `eye` looking at `target`, with image y pointing along
// -`up` (OpenCV camera: x right, y down, z forward).
Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
               const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

}  // namespace geosem
