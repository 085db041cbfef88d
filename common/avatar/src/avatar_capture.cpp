#include "modelcap/avatar/avatar_capture.hpp"

#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "modelcap/camera/rigs.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/studio/studio_subject.hpp"

namespace modelcap {

Status CaptureBuildOptions::validate() const {
  if (frame < 0) return invalidArgument(str("frame ", frame, ": frames count from 0"));
  MC_RETURN_IF_ERROR(builder.validate());
  return segmenter.validate();
}

std::vector<AvatarInputView> toAvatarInputs(const std::vector<Camera>& cameras,
                                            const std::vector<cv::Mat>& images,
                                            const std::vector<FrontEndView>& front) {
  std::vector<AvatarInputView> inputs(cameras.size());
  for (size_t v = 0; v < cameras.size(); ++v) {
    inputs[v].camera = cameras[v];
    inputs[v].image = images[v];
    inputs[v].mask = front[v].segmentation.mask;
    inputs[v].features = front[v].features;
    if (front[v].segmentation.hasPerson()) inputs[v].keyColour = front[v].segmentation.keyColour;
  }
  return inputs;
}

std::vector<AvatarInputView> frontEndInputs(const std::vector<Camera>& cameras,
                                            const std::vector<cv::Mat>& images,
                                            const SegmenterOptions& segmenter,
                                            const FeatureOptions& features) {
  std::vector<Segmenter> segmenters;
  for (size_t v = 0; v < cameras.size(); ++v) segmenters.emplace_back(segmenter);
  return toAvatarInputs(cameras, images,
                        runFrontEnd(images, cameras, &segmenters, FeatureDetector(features)));
}

Result<CaptureBuild> buildAvatarFromCapture(const std::string& dir, const CaptureBuildOptions& o,
                                            AvatarBuilder* builder) {
  MC_RETURN_IF_ERROR(o.validate());
  CaptureOpenOptions oo;
  oo.views = o.views;
  auto folder = openCaptureFolder(dir, oo);
  if (!folder.isOk()) return folder.status();
  if (o.frame >= folder->frames) {
    return invalidArgument(
        str(dir, ": has ", folder->frames, " frame(s); frame ", o.frame, " is past the end"));
  }
  CaptureBuild out;
  out.cameras = folder->cameras;
  for (size_t v = 0; v < out.cameras.size(); ++v) {
    auto img = readCaptureImage(*folder, static_cast<int>(v), o.frame);
    if (!img.isOk()) return img.status();
    out.images.push_back(*img);
  }
  std::vector<Segmenter> segmenters;
  for (size_t v = 0; v < out.cameras.size(); ++v) segmenters.emplace_back(o.segmenter);
  const FeatureDetector detector(o.builder.features);
  out.front = runFrontEnd(out.images, out.cameras, &segmenters, detector);
  const std::vector<AvatarInputView> inputs = toAvatarInputs(out.cameras, out.images, out.front);
  std::unique_ptr<AvatarBuilder> local;
  if (!builder) {
    local = std::make_unique<AvatarBuilder>(o.builder);
    builder = local.get();
  }
  out.avatar = builder->build(inputs, &out.details);
  out.avatar.seq = static_cast<uint64_t>(o.frame);
  return out;
}

cv::Mat avatarPreview(const Avatar& avatar, const std::vector<cv::Mat>& captured, int tileHeight) {
  const int th = std::max(64, tileHeight);
  const int tw = th * 4 / 3;  // the renders as wide as a 4:3 camera tile
  std::vector<cv::Mat> top;
  for (const auto& c : captured) {
    if (c.empty() || (c.type() != CV_8UC3 && c.type() != CV_8UC1)) continue;
    cv::Mat s, bgr;
    cv::resize(c, s, cv::Size(std::max(1, c.cols * th / c.rows), th), 0, 0, cv::INTER_AREA);
    if (s.type() == CV_8UC1) {
      cv::cvtColor(s, bgr, cv::COLOR_GRAY2BGR);
    } else {
      bgr = s;
    }
    top.push_back(bgr);
  }
  std::vector<cv::Mat> bottom;
  if (avatar.built()) {
    const Aabb box = boundingBox(avatar.mesh);
    RigOptions rig;
    rig.width = tw;
    rig.height = th;
    rig.distance = 4.0;
    rig.aimHeight = 0.5 * (box.min.y() + box.max.y());
    rig.verticalCoverage = 1.15 * std::max(box.size().y(), 0.5);
    std::vector<Camera> cams = ring(8, rig);
    const Eigen::Vector3d centre(0.5 * (box.min.x() + box.max.x()), 0,
                                 0.5 * (box.min.z() + box.max.z()));
    for (auto& c : cams) c.t = c.t - c.R * centre;  // ring around the avatar's own axis
    const RenderMesh mesh = toRenderMesh(avatar.mesh, avatar.texture);
    RenderOptions ro;
    ro.background = cv::Vec3b(60, 60, 60);
    applyAvatarLighting(avatar, &ro);
    Renderer r;
    RenderOutput out;
    for (const auto& c : cams) {
      if (r.render(mesh, c, ro, &out).isOk()) bottom.push_back(out.colour.clone());
    }
  }
  auto row = [](const std::vector<cv::Mat>& tiles, int h) {
    if (tiles.empty()) return cv::Mat(h, h, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::Mat r;
    cv::hconcat(tiles, r);
    return r;
  };
  cv::Mat a = row(top, th), b = row(bottom, th);
  const int w = std::max(a.cols, b.cols);
  cv::Mat sheet(2 * th + 24, w, CV_8UC3, cv::Scalar(30, 30, 30));
  a.copyTo(sheet(cv::Rect(0, 0, a.cols, th)));
  b.copyTo(sheet(cv::Rect(0, th, b.cols, th)));
  const std::string caption =
      str("avatar ", toString(avatar.status), ": ", avatar.reason.substr(0, 160));
  cv::putText(sheet, caption, cv::Point(6, 2 * th + 17), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
  return sheet;
}

Result<Avatar> groundTruthAvatar(const std::string& dir) {
  const std::string info = dir + "/groundtruth/info.json";
  auto text = readFile(info);
  if (!text.isOk()) return notFound(str(info, ": missing: the folder has no studio ground truth"));
  // The two fields this needs, without a JSON library: "subject_seed": N and the model.
  const auto seedAt = text->find("\"subject_seed\":");
  if (seedAt == std::string::npos) return invalidArgument(str(info, ": no subject_seed"));
  const auto seed =
      parseInt(trim(text->substr(seedAt + 15, text->find_first_of(",}", seedAt) - seedAt - 15)));
  if (!seed || *seed < 0) return invalidArgument(str(info, ": subject_seed is not a number"));
  const std::string model =
      text->find("studio-ellipsoids") != std::string::npos ? "ellipsoids" : "body";
  auto subject = makeStudioSubject(static_cast<uint64_t>(*seed), model);
  if (!subject.isOk()) return subject.status();
  return subjectAvatar(*subject);
}

Avatar subjectAvatar(const StudioSubject& subject) {
  Avatar a;
  a.status = AvatarStatus::kOk;
  a.reason = "the studio's ground-truth subject";
  a.source = subject.source;
  a.skeleton = subject.skeleton;
  TriMesh cut;
  cut.positions = subject.positions;
  cut.triangles = subject.triangles;
  cut.segment = subject.segment;
  cut.uvs = subject.uvs;
  for (size_t i = 0; i < subject.positions.size(); ++i) {
    SkinInfluence si;
    si.joint = subject.skinJoints[i];
    si.weight = subject.skinWeights[i];
    cut.skin.push_back(si);
  }
  // The renderer's copy is cut along the atlas seams; the avatar is the closed surface.
  a.mesh = weldUvSeams(cut);
  computeNormals(&a.mesh);
  a.texture = subject.texture;
  return a;
}

Status writeAvatarOutputs(const std::string& outDir, const Avatar& avatar,
                          const std::vector<cv::Mat>& captured) {
  std::error_code ec;
  std::filesystem::create_directories(outDir, ec);
  if (ec) return invalidArgument(str(outDir, ": cannot create the folder (", ec.message(), ")"));
  MC_RETURN_IF_ERROR(writeAvatarFile(outDir + "/avatar.binpb", avatar));
  if (!avatar.built()) return Status::ok();
  MC_RETURN_IF_ERROR(writePng(outDir + "/texture.png", avatar.texture));
  MC_RETURN_IF_ERROR(writeObj(outDir + "/avatar.obj", avatar.mesh, "texture.png"));
  return writePng(outDir + "/preview.png", avatarPreview(avatar, captured));
}

}  // namespace modelcap
