// The person's avatar in memory (paper sections 2.3-2.5): the generic H-Anim model deformed
// to the person, its skeleton moved with it, and a texture atlas from the images. The
// message (msgs/avatar.proto, modelcap.msgs.Avatar) carries the same data; the tracker and
// the exporter read it back with fromMessage.
//
// Frames and units: metres, world +Y up, the person facing +Z; the rest pose is the
// person's capture pose as the images showed it.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "avatar.pb.h"
#include "modelcap/avatar/texture.hpp"
#include "modelcap/body/mesh.hpp"
#include "modelcap/body/skeleton.hpp"
#include "modelcap/core/status.hpp"

namespace modelcap {

enum class AvatarStatus {
  kOk,       // built from every role view, every check passed
  kPartial,  // built, with doubts or estimates (flags, reason)
  kFailed,   // no avatar: the reason says what to do
};
const char* toString(AvatarStatus status);

// Bits of Avatar::flags; the same values as msgs::Avatar::Flag.
enum AvatarFlag : uint32_t {
  kAvatarMissingView = 1u << 0,
  kAvatarNoPerson = 1u << 1,
  kAvatarArmsOnBody = 1u << 2,
  kAvatarLegsHidden = 1u << 3,
  kAvatarStride = 1u << 4,
  kAvatarFeaturesPartial = 1u << 5,
  kAvatarViewsDisagree = 1u << 6,
  kAvatarPoorFit = 1u << 7,
  kAvatarObliqueView = 1u << 8,
  kAvatarBadView = 1u << 9,
  kAvatarMeshFolds = 1u << 10,
};
// "missing_view|legs_hidden" for people; "none" for 0.
std::string avatarFlagsToString(uint32_t flags);

// How well the avatar's projection fits one view it was given.
struct AvatarViewFit {
  std::string view;
  std::string role;   // "front", "back", "left", "right" or "" (no orthogonal role)
  bool used = false;  // built from it
  double iou = 0;     // silhouette IoU of the avatar's projection against the person's
};

struct Avatar {
  int64_t stampNs = 0;  // of the frame set it was built from
  uint64_t seq = 0;
  AvatarStatus status = AvatarStatus::kFailed;
  uint32_t flags = 0;
  std::string reason = "not built";
  Skeleton skeleton;  // the person's rest (capture-pose) skeleton, H-Anim names
  TriMesh mesh;       // rest pose: labels, skin weights, UVs (and corner UVs), normals
  cv::Mat texture;    // CV_8UC3 BGR atlas the UVs index
  // How the atlas was made: with lighting.estimated it is the albedo and the avatar looks as
  // the cameras saw it when drawn lit by `lighting` (a light fixed to the viewing camera);
  // otherwise it holds the colours as seen: draw it unlit.
  CameraLighting lighting;
  std::vector<std::string> views;  // built from
  std::vector<AvatarViewFit> fits;
  bool refined = false;
  std::string source;  // what it was deformed from

  bool built() const { return status != AvatarStatus::kFailed; }
};

// Checks what users of an avatar rely on: a built avatar has a skeleton, a closed manifold
// mesh with valid attributes (labels, weights summing to 1, UVs in [0,1], corner UVs when
// present) and a texture; a failed one has a reason. The message names the first problem.
Status validateAvatar(const Avatar& avatar);

// Render options that draw the avatar as its cameras saw it (see Avatar::lighting).
struct RenderOptions;
void applyAvatarLighting(const Avatar& avatar, RenderOptions* options);

// Message conversions. toMessage encodes the texture as PNG (`pngCompression` 0..9).
msgs::Avatar toMessage(const Avatar& avatar, int pngCompression = 3);
// Reads a message back; fails with a message naming the field on anything inconsistent
// (array sizes, indices, joint names that are not the H-Anim skeleton's, a texture that does
// not decode), so a tracker or exporter never works on a broken avatar.
Result<Avatar> fromMessage(const msgs::Avatar& message);

// avatar.binpb: the serialized message, written atomically; read back with the checks of
// fromMessage (a file that is not an Avatar message says so).
Status writeAvatarFile(const std::string& path, const Avatar& avatar);
Result<Avatar> readAvatarFile(const std::string& path);

}  // namespace modelcap
