// Calibrated pinhole camera with OpenCV's lens distortion model: the paper's eq. (1),
// u = M E x, extended with radial/tangential distortion.
//
// Frames and units: world and camera coordinates in metres, world +Y up. The camera frame is
// OpenCV's: +x right in the image, +y down, +z forward (optical axis). x_cam = R * x_world + t.
// Pixel coordinates follow OpenCV too: the centre of pixel (col, row) is at (col, row), so an
// image spans [-0.5, width-0.5] x [-0.5, height-0.5].
#pragma once

#include <Eigen/Core>
#include <string>

#include "modelcap/core/status.hpp"

namespace modelcap {

struct Camera {
  std::string name;  // view name ("front", ...), also the capture sub-folder name
  int width = 0;     // image size in pixels
  int height = 0;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // [fu 0 ou; 0 fv ov; 0 0 1], pixels
  // OpenCV distortion coefficients: empty (none), 4 (k1 k2 p1 p2), 5 (k1 k2 p1 p2 k3) or
  // 8 (k1 k2 p1 p2 k3 k4 k5 k6, rational model).
  Eigen::VectorXd dist;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // world -> camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // world -> camera translation, metres

  // A projected point: pixel (distorted, as the real camera sees it) and depth, the camera z
  // in metres (distance along the optical axis). inFront is false when depth <= 0; pixel is
  // then meaningless.
  struct Projection {
    Eigen::Vector2d pixel;
    double depth = 0.0;
    bool inFront = false;
  };
  // A ray in world coordinates: origin (the camera centre) + s * direction (unit), s >= 0.
  struct Ray {
    Eigen::Vector3d origin;
    Eigen::Vector3d direction;
  };

  Eigen::Vector3d toCamera(const Eigen::Vector3d& world) const { return R * world + t; }
  Eigen::Vector3d toWorld(const Eigen::Vector3d& cam) const { return R.transpose() * (cam - t); }
  // Camera centre in world coordinates: -R^T t.
  Eigen::Vector3d centre() const { return -R.transpose() * t; }
  // Optical axis (+z of the camera) in world coordinates, unit.
  Eigen::Vector3d viewDirection() const { return R.row(2).transpose(); }
  // The paper's P = M E = K [R | t] (no distortion).
  Eigen::Matrix<double, 3, 4> projectionMatrix() const;

  bool hasDistortion() const;
  // World point -> distorted pixel + depth.
  Projection project(const Eigen::Vector3d& world) const;
  // World point -> ideal (undistorted) pixel, i.e. eq. (1) exactly.
  Projection projectIdeal(const Eigen::Vector3d& world) const;
  // Normalised image coordinates (x/z, y/z) -> distorted normalised coordinates.
  Eigen::Vector2d distortNormalized(const Eigen::Vector2d& xn) const;
  // Inverse of distortNormalized by Gauss-Newton iteration (converges to ~1e-12 for the
  // distortion of real lenses inside the image); *converged (optional) reports success.
  Eigen::Vector2d undistortNormalized(const Eigen::Vector2d& xd, bool* converged = nullptr) const;
  // Distorted pixel -> normalised undistorted coordinates (x/z, y/z).
  Eigen::Vector2d pixelToNormalized(const Eigen::Vector2d& pixel) const;
  // Distorted pixel -> ideal pixel (what the same K would show without distortion).
  Eigen::Vector2d undistortPixel(const Eigen::Vector2d& pixel) const;
  // Ideal pixel -> distorted pixel.
  Eigen::Vector2d distortPixel(const Eigen::Vector2d& idealPixel) const;
  // The world ray through a (distorted) pixel.
  Ray ray(const Eigen::Vector2d& pixel) const;
  bool inImage(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < width - 0.5 &&
           pixel.y() < height - 0.5;
  }

  // Checks the invariants readers and users rely on: positive size, positive focal lengths,
  // K's last row (0 0 1), a supported distortion length, R a rotation (orthonormal, det +1
  // within kRotationTolerance), everything finite. The message names the offending field.
  Status validate() const;

  // Builds a camera at `eye` looking at `target`, image "up" along world `up`.
  // Focal length in pixels; principal point at the image centre ((w-1)/2, (h-1)/2).
  static Camera lookAt(std::string name, int width, int height, double focalPx,
                       const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                       const Eigen::Vector3d& up = Eigen::Vector3d::UnitY());
};

// Tolerance on |R^T R - I| (max element) and |det R - 1| when checking rotations.
inline constexpr double kRotationTolerance = 1e-6;

}  // namespace modelcap
