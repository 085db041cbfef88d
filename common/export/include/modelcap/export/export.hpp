// The avatar and its motion in the formats people load (paper §2.1: "Models are generated in
// the VRML-2 Humanoid Animation standard"; today: glTF 2.0, BVH, OBJ). One in-memory avatar
// (common/avatar) and one motion (a MotionClip of the avatar's kinematic model) go to every
// writer; docs/export.md says what each file holds and how to open it.
//
// Frames and units (every format): metres, +Y up, the person facing +Z. The skeleton's rest
// pose is the avatar's capture pose; a joint's animated rotation is the H-Anim Joint rotation
// of kinematics.hpp (localRotations: in the rest pose's world-aligned axes, about the joint's
// centre), the root's is the whole body's, and the root's translation moves its centre. So
//   glTF: node j has translation c_j - c_parent, rotation L_j; the skin's inverse bind
//         matrices are translations by -c_j;
//   VRML: nested Joints with center c_j (the rest centre, in the Humanoid's frame) and
//         rotation L_j; the root Joint's translation is what moves the centre;
//   BVH:  as clipToBvh (motion.hpp): centimetres, H-Anim joint names.
// Every file is written to a temporary name and renamed, so a failure leaves nothing half
// written.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "modelcap/avatar/avatar.hpp"
#include "modelcap/body/kinematics.hpp"
#include "modelcap/body/motion.hpp"
#include "modelcap/core/status.hpp"
#include "pose.pb.h"

namespace modelcap {

// The kinematic model the exporters animate an avatar with (its skeleton, all 41 DOFs).
KinematicModel avatarModel(const Avatar& avatar);

// A motion for the avatar: "arm-raise", "walk", "run", "jump" (procedural; `frames` and
// `fps`), a path ending in .bvh (retargeted onto the avatar's skeleton; CMU, Mixamo and
// H-Anim names; the file's own frame rate, and `frames` > 0 keeps the first ones), or a
// recording ending in .mcap (its /pose messages: what 'modelcap track' or a recorded graph
// wrote; the rate from their stamps).
Result<MotionClip> loadMotion(const KinematicModel& model, const std::string& source,
                              int frames = 100, double fps = 25.0);

// A tracker's pose message on the model: the root transform and the anatomical angles by
// name (angles the model has not stay at rest; angles of DOFs the model lacks are an error,
// as are a root that is not a rotation and non-finite values).
Result<Pose> poseFromMessage(const msgs::BodyPose& message, const KinematicModel& model);
// The message of a pose (the angles of every DOF of the model, the joint centres).
msgs::BodyPose poseToMessage(const KinematicModel& model, const Pose& pose,
                             const msgs::Header& header);
// A clip from a stream of pose messages: LOST ones repeat the last pose, the rate from the
// median stamp interval (or `defaultFps` with fewer than two stamps).
Result<MotionClip> clipFromPoses(const std::vector<msgs::BodyPose>& poses,
                                 const KinematicModel& model, double defaultFps = 25.0);

// A recording's /pose messages (in log order) and its /avatar (the last one, if any): the
// tracker's poses.mcap, or a bag recorded from the graph. Other topics are skipped; a /pose
// or /avatar of another type, or one that does not parse, is an error naming the file; an
// /avatar that parses but is not a usable avatar is left out with the reason (avatarProblem).
struct PoseRecording {
  std::vector<msgs::BodyPose> poses;
  std::optional<Avatar> avatar;
  std::string avatarProblem;  // why the last /avatar is not usable (then `avatar` is empty)
};
Result<PoseRecording> readPoseRecording(const std::string& mcapPath);

// The per-frame joint rotations and root position a motion gives (what every writer stores).
struct JointAnimation {
  double fps = 25.0;
  std::vector<std::vector<Eigen::Quaterniond>> rotation;  // [frame][joint] L_j (root: body)
  std::vector<Eigen::Vector3d> rootPosition;              // [frame] posed HumanoidRoot centre
  int frames() const { return static_cast<int>(rootPosition.size()); }
};
JointAnimation sampleAnimation(const KinematicModel& model, const MotionClip& clip);

// Checks an avatar before it is written: built, attributes valid. The message says what to do.
Status checkExportable(const Avatar& avatar);

struct GltfOptions {
  std::string name = "avatar";  // the scene's and the mesh's name
};
// glTF 2.0 binary: one skinned mesh (JOINTS_0/WEIGHTS_0, inverse bind matrices, the H-Anim
// node hierarchy by name), the atlas embedded as baseColorTexture (KHR_materials_unlit when the
// atlas holds the colours as seen rather than the albedo), and with a motion one animation
// (rotation channels for every joint, translation for the root, LINEAR).
Result<std::string> glbBytes(const Avatar& avatar, const JointAnimation* motion,
                             const GltfOptions& options = {});
Status writeGlb(const std::string& path, const Avatar& avatar, const JointAnimation* motion,
                const GltfOptions& options = {});

// Several avatars in one scene (the paper's Fig. 4: virtual people walking), each placed at
// `offset` (metres, world) and moved by its motion.
struct SceneAvatar {
  const Avatar* avatar = nullptr;
  const JointAnimation* motion = nullptr;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};
Result<std::string> sceneGlbBytes(const std::vector<SceneAvatar>& avatars,
                                  const GltfOptions& options = {});
// Offsets for `n` avatars walking one behind another along +Z (1.6 m apart, alternately a
// little left and right of the path).
std::vector<Eigen::Vector3d> catwalkOffsets(int n);

struct VrmlOptions {
  std::string name = "avatar";
  // The atlas PNG written beside the .wrl and referred to by its ImageTexture (a file name).
  std::string textureFile = "";  // empty: <stem>_texture.png
};
// VRML97 with the H-Anim 1.1 Humanoid, Joint, Segment and Site PROTOs: the joint hierarchy
// with its centres, one Segment per H-Anim segment holding its part of the mesh
// (IndexedFaceSet, texture coordinates, the atlas), the Sites, front and side Viewpoints; with
// a motion a looping TimeSensor, an OrientationInterpolator per joint and a
// PositionInterpolator for the root.
Result<std::string> vrmlText(const Avatar& avatar, const JointAnimation* motion,
                             const VrmlOptions& options = {});
Status writeVrml(const std::string& path, const Avatar& avatar, const JointAnimation* motion,
                 const VrmlOptions& options = {});

struct HtmlOptions {
  std::string title = "modelcap avatar";
  // Where three.js r111 is (Debian's libjs-three): three.min.js,
  // examples/js/loaders/GLTFLoader.js and examples/js/controls/OrbitControls.js are inlined.
  std::string threeDir = "/usr/share/javascript/three";
};
// One self-contained page (three.js and the .glb inlined: works from a file, no server, no
// network) that shows the textured avatar, plays its motion with play/pause and a time
// slider, and orbits with the mouse. For scripts and tests the address's fragment fixes what
// it shows: "#t=SECONDS" stops the motion there, "view=front|left|back|right" puts the camera
// where the studio's camera of that name is (640x480, 4 m away, 1.15 m high, 2.5 m seen).
Result<std::string> htmlViewer(const Avatar& avatar, const JointAnimation* motion,
                               const HtmlOptions& options = {});
Status writeHtmlViewer(const std::string& path, const Avatar& avatar, const JointAnimation* motion,
                       const HtmlOptions& options = {});

// The scene of several avatars as VRML (each Humanoid with its own DEF prefix "a1_", "a2_"...,
// standing at its offset, its atlas in textures[i]) and as files: .glb or .wrl by the name;
// for .wrl the atlases are written beside it as <stem>_texture_<i>.png.
Result<std::string> sceneVrmlText(const std::vector<SceneAvatar>& avatars,
                                  const std::vector<std::string>& textures,
                                  const VrmlOptions& options = {});
Status writeScene(const std::string& path, const std::vector<SceneAvatar>& avatars);

// BVH of the avatar's skeleton (its own bone lengths) and the motion (clipToBvh).
Status writeAvatarBvh(const std::string& path, const KinematicModel& model, const MotionClip& clip);

// OBJ + MTL + PNG of the rest pose, textured (path ends in .obj; <stem>.mtl and
// <stem>_texture.png beside it).
Status writeAvatarObj(const std::string& path, const Avatar& avatar);

}  // namespace modelcap
