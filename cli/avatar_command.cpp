// `modelcap avatar build`: the avatar of a capture folder in one process (docs/avatar.md).
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "image.pb.h"
#include "modelcap/avatar/avatar_capture.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::cli {
namespace {

struct BuildArgs {
  std::string dir;
  std::string out;
  int frame = 0;
  std::string refine = "on";
  std::string views;
  int textureSize = 1024;
};

int runBuild(const BuildArgs& a) {
  CaptureBuildOptions o;
  o.frame = a.frame;
  if (a.refine != "on" && a.refine != "off") {
    return fail(str("--refine ", a.refine, ": give on or off"));
  }
  o.builder.refine = a.refine == "on";
  o.builder.texture.size = a.textureSize;
  if (!a.views.empty()) o.views = split(a.views, ',');
  if (auto s = o.validate(); !s.isOk()) return fail(s.message());
  auto r = buildAvatarFromCapture(a.dir, o);
  if (!r) return fail(r.status().message());
  if (auto s = writeAvatarOutputs(a.out, r->avatar, r->images); !s.isOk()) return fail(s.message());
  const Avatar& av = r->avatar;
  std::printf("avatar %s: %s\n", toString(av.status), av.reason.c_str());
  if (av.built()) {
    std::printf("built from %s in %.2f s (%d vertices, %d triangles, %dx%d atlas, refine %s)\n",
                join(av.views, ",").c_str(), r->details.seconds, av.mesh.numVertices(),
                av.mesh.numTriangles(), av.texture.cols, av.texture.rows,
                av.refined ? "on" : "off");
    if (av.lighting.estimated) {
      const auto& d = av.lighting.direction;
      std::printf(
          "lighting: a lamp at each camera, ambient %.2f, direction (%.3f, %.3f, %.3f) in the "
          "camera frame; the atlas is the albedo\n",
          av.lighting.ambient, d.x(), d.y(), d.z());
    } else {
      std::printf(
          "lighting: no view-dependent shading found; the atlas holds the colours as seen\n");
    }
    for (const auto& f : av.fits) {
      std::printf("  %-8s %-6s %s IoU %.4f\n", f.view.c_str(),
                  f.role.empty() ? "-" : f.role.c_str(), f.used ? "used    " : "held out", f.iou);
    }
    std::printf("wrote %s/avatar.binpb, texture.png, avatar.obj, avatar.mtl, preview.png\n",
                a.out.c_str());
  } else {
    std::printf("wrote %s/avatar.binpb (FAILED: no mesh)\n", a.out.c_str());
  }
  return av.built() ? 0 : 4;
}

struct ExtractArgs {
  std::string bag;
  std::string out;
  std::string topic = "/avatar";
  std::string images;
};

// The last Avatar on `topic` of a bag (a recording of the avatar-builder), and the first
// frame set's camera images of another bag for the preview.
int runExtract(const ExtractArgs& a) {
  auto reader = bag::McapReader::open(a.bag);
  if (!reader) return fail(reader.status().message());
  bag::ReadFilter filter;
  filter.topics = {a.topic};
  std::string payload;
  std::string type;
  Status s = (*reader)->forEach(filter, [&](const bag::MessageView& m) {
    type = m.schema ? m.schema->name : "";
    payload = m.message.data;
    return true;
  });
  if (!s.isOk()) return fail(s.message());
  if (payload.empty())
    return fail(str(a.bag, ": no message on ", a.topic, " (see 'modelcap bag info')"));
  if (type != "modelcap.msgs.Avatar") {
    return fail(str(a.bag, ": ", a.topic, " carries ", type.empty() ? "no schema" : type,
                    ", not modelcap.msgs.Avatar"));
  }
  msgs::Avatar msg;
  if (!msg.ParseFromString(payload))
    return fail(str(a.bag, ": the last ", a.topic, " message does not parse"));
  auto avatar = fromMessage(msg);
  if (!avatar) return fail(str(a.bag, ": ", avatar.status().message()));
  std::vector<cv::Mat> captured;
  if (!a.images.empty()) {
    auto imgs = bag::McapReader::open(a.images);
    if (!imgs) return fail(imgs.status().message());
    std::map<std::string, cv::Mat> byTopic;
    std::vector<std::string> order;
    s = (*imgs)->forEach({}, [&](const bag::MessageView& m) {
      if (!m.schema || m.schema->name != "modelcap.msgs.Image" || !m.channel) return true;
      const std::string& t = m.channel->topic;
      if (byTopic.count(t) || !startsWith(t, "/camera/") || !endsWith(t, "/image")) return true;
      msgs::Image im;
      if (!im.ParseFromString(m.message.data) || im.header().seq() != avatar->seq) return true;
      auto bgr = fromImageMsg(im);
      if (!bgr) return true;
      byTopic[t] = *bgr;
      order.push_back(t);
      return true;
    });
    if (!s.isOk()) return fail(s.message());
    for (const auto& t : order) captured.push_back(byTopic[t]);
  }
  if (auto w = writeAvatarOutputs(a.out, *avatar, captured); !w.isOk()) return fail(w.message());
  std::printf("avatar %s: %s\n", toString(avatar->status), avatar->reason.c_str());
  std::printf("wrote %s/avatar.binpb%s\n", a.out.c_str(),
              avatar->built() ? ", texture.png, avatar.obj, avatar.mtl, preview.png" : "");
  return avatar->built() ? 0 : 4;
}

}  // namespace

void addAvatarCommand(CLI::App& app, Globals& /*g*/, Runner& run) {
  auto* avatar = app.add_subcommand("avatar", "Build the person's avatar (paper sections 2.3-2.5)");
  avatar->require_subcommand(1);
  auto a = std::make_shared<BuildArgs>();
  auto* build = avatar->add_subcommand(
      "build",
      "Segment a capture folder's frame, find the body features and deform the generic H-Anim "
      "model to the person in the views with an orthogonal role (front, left, back, right); "
      "other views are held out. Writes OUT/avatar.binpb, texture.png, avatar.obj + .mtl and "
      "preview.png. Exit 4 when no avatar could be built (the reason says why).");
  build->add_option("dir", a->dir, "Capture folder (docs/capture-folder.md)")
      ->required()
      ->check(CLI::ExistingDirectory);
  build->add_option("--out", a->out, "Output folder (created)")->required();
  build->add_option("--frame", a->frame, "Frame to build from (the capture pose)")
      ->capture_default_str();
  build
      ->add_option("--refine", a->refine,
                   "on|off: move the surface until it fits every silhouette (beyond the paper)")
      ->capture_default_str();
  build->add_option("--views", a->views, "Comma-separated views to read (default: all)");
  build->add_option("--texture-size", a->textureSize, "Atlas size, texels (power of two)")
      ->capture_default_str();
  build->callback([a, &run] { run = [a] { return runBuild(*a); }; });

  auto e = std::make_shared<ExtractArgs>();
  auto* extract = avatar->add_subcommand(
      "extract",
      "Take the last avatar of a recording (the avatar-builder's /avatar) and write the files "
      "'avatar build' writes; --images takes the preview's captured views from a camera bag");
  extract->add_option("bag", e->bag, "MCAP bag with the avatar")
      ->required()
      ->check(CLI::ExistingFile);
  extract->add_option("--out", e->out, "Output folder (created)")->required();
  extract->add_option("--topic", e->topic, "Topic of the avatar")->capture_default_str();
  extract->add_option("--images", e->images, "MCAP bag with /camera/<view>/image for the preview")
      ->check(CLI::ExistingFile);
  extract->callback([e, &run] { run = [e] { return runExtract(*e); }; });
}

}  // namespace modelcap::cli
