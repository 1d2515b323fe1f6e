#include "geosem/core/pose.h"

#include <cmath>
#include <sstream>

#include "geosem/core/error.h"

namespace geosem {

std::string StereoBaselineProblem(const Rigid3d& left_cam_from_world, const Rigid3d& right_cam_from_world) {
  const Rigid3d right_from_left = right_cam_from_world * left_cam_from_world.Inverse();
  const Eigen::Vector3d c = right_from_left.Inverse().translation;  // right centre in the left frame
  std::ostringstream os;
  os << "right camera centre (" << c.x() << ", " << c.y() << ", " << c.z() << ") m in the left camera's frame";
  const double norm = c.norm();
  if (!std::isfinite(norm) || norm <= 1e-9) return "zero stereo baseline: the two cameras coincide (" + os.str() + ")";
  if (std::abs(c.z()) >= std::hypot(c.x(), c.y()))
    return "the stereo baseline is mostly along the optical axis (" + os.str() +
           "): one camera is in front of the other, not beside it";
  if (std::abs(c.y()) >= std::abs(c.x()))
    return "the stereo baseline is mostly vertical (" + os.str() + "); geosem matches horizontal pairs only";
  return "";
}

Rigid3d Rigid3d::FromWxyz(double qw, double qx, double qy, double qz, const Eigen::Vector3d& t,
                          const std::string& where, double tol) {
  GEOSEM_CHECK(std::isfinite(qw) && std::isfinite(qx) && std::isfinite(qy) && std::isfinite(qz),
               where, ": quaternion has non-finite components");
  GEOSEM_CHECK(t.allFinite(), where, ": translation has non-finite components");
  const double n = std::sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
  GEOSEM_CHECK(std::abs(n - 1.0) <= tol, where, ": quaternion (w,x,y,z) = (", qw, ", ", qx, ", ", qy, ", ", qz,
               ") is not unit (norm ", n, ")");
  return Rigid3d(Eigen::Quaterniond(qw / n, qx / n, qy / n, qz / n), t);
}

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix3d& R, const Eigen::Vector3d& t, const std::string& where,
                            double tol) {
  GEOSEM_CHECK(R.allFinite() && t.allFinite(), where, ": pose has non-finite entries");
  const double ortho = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  GEOSEM_CHECK(ortho <= tol, where, ": rotation is not orthonormal (max |R R^T - I| = ", ortho, ")");
  GEOSEM_CHECK(R.determinant() > 0, where, ": rotation has determinant ", R.determinant(), ", expected +1");
  Eigen::Quaterniond q(R);
  q.normalize();
  return Rigid3d(q, t);
}

Rigid3d Rigid3d::FromMatrix4(const Eigen::Matrix4d& T, const std::string& where, double tol) {
  GEOSEM_CHECK(std::abs(T(3, 0)) <= tol && std::abs(T(3, 1)) <= tol && std::abs(T(3, 2)) <= tol &&
                   std::abs(T(3, 3) - 1) <= tol,
               where, ": last row of the 4x4 pose must be (0 0 0 1)");
  return FromMatrix(T.topLeftCorner<3, 3>(), T.topRightCorner<3, 1>(), where, tol);
}

Eigen::Matrix4d Rigid3d::Matrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = R();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up);
  if (x.norm() < 1e-9) x = z.unitOrthogonal();
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam_R;
  world_from_cam_R.col(0) = x;
  world_from_cam_R.col(1) = y;
  world_from_cam_R.col(2) = z;
  Eigen::Quaterniond q(world_from_cam_R);
  q.normalize();
  return Rigid3d(q, eye).Inverse();
}

}  // namespace geosem
