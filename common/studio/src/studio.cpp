#include "modelcap/studio/studio.hpp"

#include <cmath>
#include <filesystem>

#include "modelcap/body/bvh.hpp"
#include "modelcap/camera/rigs.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

Status parseImageSize(const std::string& text, int* width, int* height) {
  auto parts = split(text, 'x');
  if (parts.size() != 2)
    return invalidArgument(str("size '", text, "': expected WIDTHxHEIGHT, e.g. 640x480"));
  auto w = parseInt(parts[0]), h = parseInt(parts[1]);
  if (!w || !h || *w < 16 || *h < 16 || *w > 8192 || *h > 8192)
    return invalidArgument(
        str("size '", text, "': expected WIDTHxHEIGHT with 16..8192 pixels each"));
  *width = static_cast<int>(*w);
  *height = static_cast<int>(*h);
  return Status::ok();
}

Result<std::vector<Camera>> makeRig(const std::string& rig, int width, int height) {
  RigOptions o;
  o.width = width;
  o.height = height;
  // Framed for the tallest subject (1.9 m) with the arms raised overhead: the views see
  // y = -0.1 .. 2.4 m at the subject.
  o.aimHeight = kStudioAimHeight;
  o.verticalCoverage = kStudioVerticalCoverage;
  if (auto s = o.validate(); !s.isOk()) return s;
  if (rig == "orthogonal4") return orthogonal4(o);
  if (startsWith(rig, "ring")) {
    auto n = parseInt(rig.substr(4));
    if (n && *n >= 1 && *n <= 64) return ring(static_cast<int>(*n), o);
  }
  return invalidArgument(str("rig '", rig, "': expected orthogonal4 or ringN (N = 1..64)"));
}

Status StudioOptions::validate() const {
  if (width < 16 || height < 16) return invalidArgument("studio: image size too small");
  if (frames < 0) return invalidArgument("studio: frames must be >= 0");
  if (leadIn < 0 || leadIn > 10000)
    return invalidArgument("studio: lead-in must be in 0..10000 frames");
  if (!(fps > 0) || !std::isfinite(fps)) return invalidArgument("studio: fps must be > 0");
  if (start < 0) return invalidArgument("studio: start must be >= 0 (a frame of the BVH file)");
  if (stride < 1 || stride > 1000) return invalidArgument("studio: stride must be in 1..1000");
  const bool bvh = endsWith(motion, ".bvh") || endsWith(motion, ".BVH");
  if ((start != 0 || stride != 1) && !bvh) {
    return invalidArgument(str("studio: start and stride select frames of a BVH file; motion '",
                               motion.empty() ? "still" : motion,
                               "' is generated (give its frames and fps instead)"));
  }
  if (auto r = RealismOptions::preset(realism); !r) return r.status();
  return Status::ok();
}

Studio::~Studio() = default;

Result<std::unique_ptr<Studio>> Studio::create(const StudioOptions& options) {
  MC_RETURN_IF_ERROR(options.validate());
  std::unique_ptr<Studio> st(new Studio());
  st->options_ = options;
  auto cams = makeRig(options.rig, options.width, options.height);
  if (!cams) return cams.status();
  st->cameras_ = std::move(*cams);
  // Cheap checks before the subject is built.
  const std::string& mo = options.motion;
  const bool bvhMotion = endsWith(mo, ".bvh") || endsWith(mo, ".BVH");
  if (!(mo.empty() || mo == "still" || mo == "arm-raise" || mo == "walk" || mo == "run" ||
        mo == "jump" || bvhMotion))
    return invalidArgument(
        str("motion '", mo, "': expected still, arm-raise, walk, run, jump or a .bvh file"));
  if (bvhMotion && !std::filesystem::exists(mo))
    return notFound(str(mo, ": BVH file does not exist"));
  auto subject = makeStudioSubject(options.subjectSeed, options.subjectModel);
  if (!subject) return subject.status();
  st->subject_ = std::move(*subject);
  st->model_ = std::make_unique<KinematicModel>(st->subject_.skeleton, DofSet::kFull);
  const KinematicModel& model = *st->model_;
  ProceduralOptions po;
  po.fps = options.fps;
  po.frames = options.frames > 0 ? options.frames : 100;
  const std::string& m = options.motion;
  if (m.empty() || m == "still") {
    st->clip_.fps = options.fps;
    st->clip_.frames.assign(static_cast<size_t>(options.frames > 0 ? options.frames : 1),
                            model.zeroPose());
  } else if (m == "arm-raise") {
    st->clip_ = armRaiseMotion(model, po);
  } else if (m == "walk") {
    st->clip_ = walkMotion(model, po);
  } else if (m == "run") {
    st->clip_ = runMotion(model, po);
  } else if (m == "jump") {
    st->clip_ = jumpMotion(model, po);
  } else if (endsWith(m, ".bvh") || endsWith(m, ".BVH")) {
    auto bvh = readBvhFile(m);
    if (!bvh) return bvh.status();
    auto clip = retargetBvh(*bvh, model);
    if (!clip) return Status(clip.status().code(), str(m, ": ", clip.status().message()));
    st->clip_ = std::move(*clip);
    const int total = static_cast<int>(st->clip_.frames.size());
    if (options.start >= total) {
      return invalidArgument(str(m, ": has ", total, " frames; start ", options.start,
                                 " is past its end"));
    }
    if (options.start > 0 || options.stride > 1) {
      std::vector<Pose> kept;
      for (int i = options.start; i < total; i += options.stride)
        kept.push_back(std::move(st->clip_.frames[static_cast<size_t>(i)]));
      st->clip_.frames = std::move(kept);
      st->clip_.fps /= options.stride;
    }
    if (options.frames > 0 && static_cast<int>(st->clip_.frames.size()) > options.frames)
      st->clip_.frames.resize(static_cast<size_t>(options.frames));
  } else {
    return invalidArgument(
        str("motion '", m, "': expected still, arm-raise, walk, run, jump or a .bvh file"));
  }
  if (st->clip_.frames.empty()) return invalidArgument(str("motion '", m, "': no frames"));
  if (options.centre) centreClip(model, &st->clip_);
  if (options.leadIn > 0) st->clip_ = withLeadIn(model, st->clip_, options.leadIn);
  auto realism = RealismOptions::preset(options.realism, options.subjectSeed);
  if (!realism) return realism.status();
  st->renderOptions_.realism = *realism;
  return st;
}

int64_t Studio::stampNs(int frame) const {
  return static_cast<int64_t>(std::llround(static_cast<double>(frame) * 1e9 / clip_.fps));
}

std::vector<ViewPoint> projectPoints(const Camera& camera,
                                     const std::vector<Eigen::Vector3d>& points,
                                     const RenderOutput& render) {
  std::vector<ViewPoint> out;
  out.reserve(points.size());
  for (const auto& p : points) {
    ViewPoint v;
    auto pr = camera.project(p);
    v.pixel = pr.pixel;
    v.depth = pr.depth;
    v.inImage = pr.inFront && camera.inImage(pr.pixel);
    if (v.inImage && !render.depth.empty()) {
      const int c = static_cast<int>(std::lround(pr.pixel.x())),
                r = static_cast<int>(std::lround(pr.pixel.y()));
      const int cc = std::clamp(c, 0, camera.width - 1), rr = std::clamp(r, 0, camera.height - 1);
      const float d = render.depth.at<float>(rr, cc);
      v.onMask = render.mask.at<uchar>(rr, cc) != 0;
      v.visible = d > 0 && pr.depth <= d + kVisibleTol;
    }
    out.push_back(v);
  }
  return out;
}

Status Studio::frame(int index, StudioFrame* out, bool render) {
  if (index < 0 || index >= frames())
    return invalidArgument(str("studio: no frame ", index, " (", frames(), " frames)"));
  out->index = index;
  out->stampNs = stampNs(index);
  out->pose = clip_.frames[static_cast<size_t>(index)];
  FkResult fk;
  forwardKinematics(*model_, out->pose, &fk, false);
  const int nj = model_->skeleton().size();
  out->jointPositions.resize(static_cast<size_t>(nj));
  out->segmentRotations.resize(static_cast<size_t>(nj));
  for (int j = 0; j < nj; ++j) {
    out->jointPositions[static_cast<size_t>(j)] = fk.jointPosition(*model_, j);
    out->segmentRotations[static_cast<size_t>(j)] = fk.world_T_segment[static_cast<size_t>(j)].R;
  }
  out->localRotations = model_->localRotations(out->pose);
  out->landmarks = poseLandmarks(subject_, fk);
  out->views.clear();
  if (!render) return Status::ok();
  toRenderMesh(subject_, poseVertices(subject_, fk), &mesh_);
  out->views.resize(cameras_.size());
  for (size_t v = 0; v < cameras_.size(); ++v) {
    StudioView& view = out->views[v];
    MC_RETURN_IF_ERROR(renderer_.render(mesh_, cameras_[v], renderOptions_, &view.render));
    view.joints = projectPoints(cameras_[v], out->jointPositions, view.render);
    view.landmarks = projectPoints(cameras_[v], out->landmarks, view.render);
  }
  return Status::ok();
}

std::vector<PartLabel> partLabelTable(const Skeleton& skeleton) {
  std::vector<PartLabel> rows{{0, "background", ""}};
  for (int j = 1; j < skeleton.size(); ++j)
    rows.push_back({j, skeleton.joint(j).segment, skeleton.joint(j).name});
  return rows;
}

}  // namespace modelcap
