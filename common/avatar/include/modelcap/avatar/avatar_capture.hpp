// `modelcap avatar build` in one process: a capture folder's frame through the front end
// (segmenter, feature detector) into the avatar builder, and the files it writes:
//   OUT/avatar.binpb     the Avatar message (msgs/avatar.proto)
//   OUT/texture.png      the atlas
//   OUT/avatar.obj/.mtl  the rest-pose mesh, textured (v, vt, vn)
//   OUT/preview.png      the captured views above, the avatar rendered from 8 directions below
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "modelcap/avatar/builder.hpp"
#include "modelcap/camera/camera.hpp"
#include "modelcap/features/front_end.hpp"
#include "modelcap/segment/segmenter.hpp"
#include "modelcap/studio/studio_subject.hpp"

namespace modelcap {

struct CaptureBuildOptions {
  AvatarBuilderOptions builder;
  SegmenterOptions segmenter;
  int frame = 0;
  std::vector<std::string> views;  // empty: every view of the calibration

  Status validate() const;
};

struct CaptureBuild {
  Avatar avatar;
  AvatarBuildDetails details;
  std::vector<Camera> cameras;  // of the folder (or the selection), calibration order
  std::vector<cv::Mat> images;  // the frame's images
  std::vector<FrontEndView> front;
};

// The builder's inputs from the front end's output: each view's camera, image, mask, features
// and key colour.
std::vector<AvatarInputView> toAvatarInputs(const std::vector<Camera>& cameras,
                                            const std::vector<cv::Mat>& images,
                                            const std::vector<FrontEndView>& front);
// The front end (segmenter, feature detector) run on one frame set, as builder inputs.
std::vector<AvatarInputView> frontEndInputs(const std::vector<Camera>& cameras,
                                            const std::vector<cv::Mat>& images,
                                            const SegmenterOptions& segmenter = {},
                                            const FeatureOptions& features = {});

// Reads frame `options.frame` of the capture folder, runs the front end on every view and
// builds the avatar from the views with an orthogonal role (the others are held out and
// only measured). Fails only when the folder cannot be read; a person the builder cannot
// model gives a FAILED avatar with its reason.
Result<CaptureBuild> buildAvatarFromCapture(const std::string& dir,
                                            const CaptureBuildOptions& options,
                                            AvatarBuilder* builder = nullptr);

// The captured views in a row above the avatar rendered from 8 directions around it (lit,
// textured), each tile `tileHeight` pixels tall.
cv::Mat avatarPreview(const Avatar& avatar, const std::vector<cv::Mat>& captured,
                      int tileHeight = 240);

// The studio's own subject of a capture folder as an avatar (groundtruth/info.json names the
// seed and the model): its true skeleton, mesh, skin weights and texture. What a tracker does
// with the avatar it would have if the builder were perfect (an upper bound). The renderer's
// mesh, cut along the atlas seams, is welded back into the closed surface (UVs per corner).
Result<Avatar> groundTruthAvatar(const std::string& dir);
// A studio subject as an avatar (what groundTruthAvatar gives for its folder).
Avatar subjectAvatar(const StudioSubject& subject);

// Writes avatar.binpb, texture.png, avatar.obj + avatar.mtl and preview.png into `outDir`
// (created when missing). A FAILED avatar writes avatar.binpb only.
Status writeAvatarOutputs(const std::string& outDir, const Avatar& avatar,
                          const std::vector<cv::Mat>& captured);

}  // namespace modelcap
