#include "modelcap/exporter/exporter_node.hpp"

#include <filesystem>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

Status ExporterNodeOptions::validate() const {
  if (outDir.empty())
    return invalidArgument("exporter: out_dir is not set: say where the files go");
  if (formats.empty()) return invalidArgument("exporter: no formats (give glb, wrl, bvh, obj)");
  for (const auto& f : formats) {
    if (f != "glb" && f != "wrl" && f != "bvh" && f != "obj") {
      return invalidArgument(str("exporter: format '", f, "': give glb, wrl, bvh or obj"));
    }
  }
  if (frames < 1) return invalidArgument("exporter: frames must be >= 1");
  if (!(fps > 0 && fps <= 1000)) return invalidArgument("exporter: fps must be in (0, 1000]");
  return Status::ok();
}

Result<ExporterNodeOptions> declareExporterParams(ParamSet& p) {
  ExporterNodeOptions o;
  o.outDir = p.declare("out_dir", std::string(), "folder the files are written to (created)");
  const std::string formats =
      join(p.declare("formats", std::vector<std::string>{"glb", "wrl", "bvh", "obj"},
                     "of glb, wrl, bvh, obj: glb,wrl or [glb, wrl]"),
           ",");
  o.motion = p.declare("motion", std::string(),
                       "the avatar's files' motion: walk, run, jump, arm-raise or a .bvh file");
  o.frames = p.declare("frames", o.frames, "frames of a procedural motion");
  o.fps = p.declare("fps", o.fps, "frame rate of a procedural motion");
  o.formats.clear();
  for (const auto& f : split(formats, ',')) {
    if (!trim(f).empty()) o.formats.push_back(trim(f));
  }
  return o;
}

Result<std::unique_ptr<ExporterLogic>> ExporterLogic::create(const ExporterNodeOptions& options) {
  MC_RETURN_IF_ERROR(options.validate());
  std::error_code ec;
  std::filesystem::create_directories(options.outDir, ec);
  if (ec)
    return invalidArgument(
        str("exporter: ", options.outDir, ": cannot create the folder (", ec.message(), ")"));
  return std::unique_ptr<ExporterLogic>(new ExporterLogic(options));
}

msgs::ExportReport ExporterLogic::write(const std::string& stem, const MotionClip* clip,
                                        const msgs::Header& header) {
  msgs::ExportReport r;
  *r.mutable_header() = header;
  std::vector<std::string> problems;
  std::optional<JointAnimation> anim;
  if (clip) anim = sampleAnimation(*model_, *clip);
  auto record = [&](const std::string& path, const std::string& format) {
    auto bytes = readFile(path);
    if (!bytes.isOk()) return;
    auto* f = r.add_files();
    f->set_path(std::filesystem::path(path).filename().string());  // relative to out_dir
    f->set_bytes(bytes->size());
    f->set_fnv1a64(fnv1a64(*bytes));
    f->set_format(format);
  };
  for (const auto& format : options_.formats) {
    const std::string path = str(options_.outDir, "/", stem, ".", format);
    Status s;
    if (format == "glb") {
      s = writeGlb(path, *avatar_, anim ? &*anim : nullptr);
    } else if (format == "wrl") {
      s = writeVrml(path, *avatar_, anim ? &*anim : nullptr);
      if (s.isOk()) record(str(options_.outDir, "/", stem, "_texture.png"), "png");
    } else if (format == "bvh") {
      if (!clip) continue;  // a BVH is a motion
      s = writeAvatarBvh(path, *model_, *clip);
    } else {
      if (clip && stem != "avatar") continue;  // the rest pose only, once
      s = writeAvatarObj(path, *avatar_);
      if (s.isOk()) record(str(options_.outDir, "/", stem, ".mtl"), "mtl");
    }
    if (s.isOk()) {
      record(path, format);
    } else {
      problems.push_back(str(format, ": ", s.message()));
    }
  }
  r.set_reason(problems.empty() ? "ok" : join(problems, "; "));
  return r;
}

msgs::ExportReport ExporterLogic::onAvatar(const msgs::Avatar& m) {
  auto a = fromMessage(m);
  msgs::ExportReport r;
  *r.mutable_header() = m.header();
  if (!a.isOk()) {
    r.set_reason(str("the avatar message is broken (", a.status().message(), "): nothing written"));
    return r;
  }
  if (!a->built()) {
    r.set_reason(str("the avatar is FAILED (", a->reason, "): nothing written"));
    return r;
  }
  avatar_ = std::move(*a);
  model_ = std::make_unique<KinematicModel>(avatarModel(*avatar_));
  std::optional<MotionClip> clip;
  if (!options_.motion.empty()) {
    auto c = loadMotion(*model_, options_.motion, options_.frames, options_.fps);
    if (!c.isOk()) {
      msgs::ExportReport bad = write("avatar", nullptr, m.header());
      bad.set_reason(str("motion '", options_.motion, "': ", c.status().message(),
                         "; the rest pose was written"));
      return bad;
    }
    clip = std::move(*c);
  }
  return write("avatar", clip ? &*clip : nullptr, m.header());
}

void ExporterLogic::onPose(const msgs::BodyPose& pose) {
  if (poses_.size() >= options_.maxPoses) poses_.erase(poses_.begin());
  poses_.push_back(pose);
}

std::optional<msgs::ExportReport> ExporterLogic::finish() {
  if (!avatar_ || poses_.empty()) return std::nullopt;
  auto clip = clipFromPoses(poses_, *model_);
  if (!clip.isOk()) {
    msgs::ExportReport r;
    *r.mutable_header() = poses_.back().header();
    r.set_reason(str("the tracked motion was not written: ", clip.status().message()));
    return r;
  }
  return write("tracked", &*clip, poses_.back().header());
}

int runExporterNode(Node& node, const ExporterNodeOptions& options) {
  auto created = ExporterLogic::create(options);
  if (!created) {
    node.error(created.status().message());
    return 1;
  }
  ExporterLogic& logic = **created;
  auto pub = node.advertise<msgs::ExportReport>("export/written", QoS::latched(4));
  if (!pub) {
    node.error(pub.status().message());
    return 1;
  }
  auto report = [&](const msgs::ExportReport& r) {
    std::vector<std::string> names;
    for (const auto& f : r.files()) names.push_back(f.path());
    if (r.reason() == "ok") {
      node.info(str("wrote ", join(names, ", ")));
    } else {
      node.warn(str(names.empty() ? "" : str("wrote ", join(names, ", "), "; "), r.reason()));
    }
    if (Status s = pub->publish(r); !s.isOk()) node.warn(s.message());
  };
  auto avatarSub = node.subscribe<msgs::Avatar>(
      "avatar", [&](const msgs::Avatar& a, const MessageInfo&) { report(logic.onAvatar(a)); },
      QoS::latched(1));
  if (!avatarSub) {
    node.error(avatarSub.status().message());
    return 1;
  }
  auto poseSub = node.subscribe<msgs::BodyPose>(
      "pose", [&](const msgs::BodyPose& p, const MessageInfo&) { logic.onPose(p); });
  if (!poseSub) {
    node.error(poseSub.status().message());
    return 1;
  }
  node.info(str("exporting ", join(options.formats, ","), " to ", options.outDir));
  const int rc = node.spin();
  if (auto r = logic.finish()) report(*r);
  return rc;
}

}  // namespace modelcap
