// Standard camera rigs around a person standing at the world origin (feet at y = 0, facing +Z,
// H-Anim convention: the person's left is +X).
#pragma once

#include <vector>

#include "modelcap/camera/camera.hpp"

namespace modelcap {

struct RigOptions {
  int width = 640;  // image size in pixels, 320x240 .. 1920x1080 (any aspect)
  int height = 480;
  double distance = 4.0;    // horizontal distance from the Y axis to each camera centre, metres
  double aimHeight = 0.95;  // height of the camera centres and of the point they look at, metres
  // Vertical extent of the world seen at `distance`, metres. 2.3 m makes a 1.9 m person fill
  // ~83% of the image height; with a 4:3 image the 3.07 m horizontal extent holds a 1.9 m arm
  // span. The focal length follows: f = (height / 2) * distance / (verticalCoverage / 2).
  double verticalCoverage = 2.3;
  Eigen::VectorXd dist;  // distortion given to every camera (default none)

  Status validate() const;
};

// The paper's four orthogonal views, in this order, all looking horizontally at the Y axis:
//   front: on +Z looking towards -Z (sees the person's face; the person's left, +X, is on the
//          image right);
//   left:  on +X looking towards -X (on the person's LEFT side, sees their left flank);
//   back:  on -Z looking towards +Z;
//   right: on -X looking towards +X (on the person's right side).
// This is ring(4) with names: each view is the previous one turned +90 degrees about +Y.
std::vector<Camera> orthogonal4(const RigOptions& options = {});

// Both rig functions abort on invalid options: check user-supplied ones with validate() first.
// n cameras evenly spaced on a horizontal circle, camera i at angle 2*pi*i/n about +Y from the
// front position (+Z), named "cam00", "cam01", ...; n >= 1.
std::vector<Camera> ring(int n, const RigOptions& options = {});

// Focal length in pixels the rig options imply.
double rigFocalPx(const RigOptions& options);

}  // namespace modelcap
