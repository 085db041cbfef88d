// `modelcap studio render|sheet|bag`: the synthetic studio on disk (docs/capture-folder.md).
#include <cstdio>
#include <map>

#include "commands.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/type_support.hpp"
#include "modelcap/studio/capture_folder.hpp"
#include "modelcap/studio/studio_capture.hpp"

namespace modelcap::cli {
namespace {

struct RenderArgs {
  uint64_t subject = 1;
  std::string subjectModel = "body";
  std::string rig = "orthogonal4";
  std::string size = "640x480";
  std::string motion = "still";
  int frames = 0;
  double fps = 25.0;
  std::string realism = "clean";
  int leadIn = 0;
  bool centre = false;
  int start = 0;
  int stride = 1;
  std::string out;
  bool quiet = false;
};

int runRender(const RenderArgs& a) {
  StudioOptions o;
  o.subjectSeed = a.subject;
  o.subjectModel = a.subjectModel;
  o.rig = a.rig;
  if (auto s = parseImageSize(a.size, &o.width, &o.height); !s.isOk()) return fail(s.message());
  o.motion = a.motion;
  o.frames = a.frames;
  o.fps = a.fps;
  o.realism = a.realism;
  o.leadIn = a.leadIn;
  o.centre = a.centre;
  o.start = a.start;
  o.stride = a.stride;
  auto studio = Studio::create(o);
  if (!studio) return fail(studio.status().message());
  auto s = writeStudioCapture(**studio, a.out, [&](int done, int total) {
    if (!a.quiet && (done == total || done % 10 == 0))
      std::fprintf(stderr, "\rframe %d/%d", done, total);
    if (!a.quiet && done == total) std::fprintf(stderr, "\n");
  });
  if (!s.isOk()) return fail(s.message());
  std::printf("wrote %d frame(s) x %zu view(s) of subject %llu to %s\n", (*studio)->frames(),
              (*studio)->cameras().size(), static_cast<unsigned long long>(a.subject),
              a.out.c_str());
  return 0;
}

struct SheetArgs {
  std::string dir;
  std::string out;
  int frame = 0;
  int tileWidth = 320;
  int columns = 2;
  std::string layer = "colour";
};

int runSheet(const SheetArgs& a) {
  SheetOptions o;
  o.frame = a.frame;
  o.tileWidth = a.tileWidth;
  o.columns = a.columns;
  o.layer = a.layer;
  auto sheet = makeContactSheet(a.dir, o);
  if (!sheet) return fail(sheet.status().message());
  if (auto s = writePng(a.out, *sheet); !s.isOk()) return fail(s.message());
  std::printf("wrote %s (%dx%d)\n", a.out.c_str(), sheet->cols, sheet->rows);
  return 0;
}

struct BagArgs {
  std::vector<std::string> params;  // camera-node parameters name=value
  std::string out;
  std::string compression = "zstd";
};

// Writes exactly what modelcap-camera publishes for the given parameters into an MCAP bag
// (Protobuf profile; latched messages at time 0, every frame set at its stamp), without a graph.
int runBag(const BagArgs& a) {
  ParamSet params;
  for (const auto& p : a.params)
    if (auto s = params.addOverride(p); !s.isOk()) return fail(s.message());
  CameraNodeConfig config = declareCameraParams(params);
  if (auto s = params.check(); !s.isOk()) return fail(s.message());
  config.loop = false;
  auto source = openFrameSource(config);
  if (!source) return fail(source.status().message());
  bag::WriterOptions wo;
  auto comp = bag::parseCompression(a.compression);
  if (!comp) return fail(comp.status().message());
  wo.compression = *comp;
  wo.compressionLevel = 9;
  auto writer = bag::McapWriter::open(a.out, wo);
  if (!writer) return fail(writer.status().message());
  std::map<std::string, uint16_t> channels;
  std::map<uint16_t, uint32_t> seqs;
  auto write = [&](const TopicMessage& m) -> Status {
    const std::string topic = "/" + m.topic;
    auto it = channels.find(topic);
    if (it == channels.end()) {
      const TypeInfo& t = typeInfo(m.message->GetDescriptor());
      auto ch = (*writer)->addProtobufTopic(topic, t.name, t.descriptorSet);
      if (!ch) return ch.status();
      it = channels.emplace(topic, *ch).first;
    }
    std::string bytes;
    if (!m.message->SerializeToString(&bytes)) return internalError("cannot serialize " + topic);
    const uint64_t t = static_cast<uint64_t>(m.stampNs);
    return (*writer)->write(it->second, seqs[it->second]++, t, t, bytes);
  };
  for (const auto& m : latchedMessages(**source, config))
    if (auto s = write(m); !s.isOk()) return fail(s.message());
  FrameSet set;
  std::vector<TopicMessage> msgs;
  int64_t n = 0;
  for (;; ++n) {
    auto more = readFrameSet(**source, config, n, 0, &set);
    if (!more) return fail(more.status().message());
    if (!*more) break;
    if (auto s = frameMessages(**source, config, set, &msgs); !s.isOk()) return fail(s.message());
    for (const auto& m : msgs)
      if (auto s = write(m); !s.isOk()) return fail(s.message());
  }
  if (auto s = (*writer)->close(); !s.isOk()) return fail(s.message());
  std::printf("wrote %s: %lld frame set(s), %zu topic(s)\n", a.out.c_str(),
              static_cast<long long>(n), channels.size());
  return 0;
}

}  // namespace

void addStudioCommand(CLI::App& app, Globals& /*g*/, Runner& run) {
  auto* studio = app.add_subcommand(
      "studio", "Synthetic studio: render captures with ground truth, contact sheets");
  studio->require_subcommand(1);

  auto ra = std::make_shared<RenderArgs>();
  auto* render = studio->add_subcommand(
      "render",
      "Render a subject into a capture folder plus DIR/groundtruth (see docs/capture-folder.md)");
  render->add_option("--subject", ra->subject, "Subject seed (shape, size, clothing)")
      ->capture_default_str();
  render
      ->add_option("--subject-model", ra->subjectModel,
                   "body (parametric person) or ellipsoids (quick stand-in)")
      ->capture_default_str();
  render->add_option("--rig", ra->rig, "orthogonal4 (front, left, back, right) or ringN")
      ->capture_default_str();
  render->add_option("--size", ra->size, "Image size WIDTHxHEIGHT")->capture_default_str();
  render
      ->add_option("--motion", ra->motion,
                   "still (capture pose), arm-raise, walk, run, jump or FILE.bvh")
      ->capture_default_str();
  render
      ->add_option("--frames", ra->frames, "Frames (0: 1 for still, 100 for motions, all of a BVH)")
      ->capture_default_str();
  render->add_option("--fps", ra->fps, "Frame rate of still and procedural motions")
      ->capture_default_str();
  render->add_option("--realism", ra->realism, "clean, studio or harsh")->capture_default_str();
  render
      ->add_option("--lead-in", ra->leadIn,
                   "Frames before the motion that blend from the capture pose into its first frame "
                   "(so a tracker starting in the capture pose can follow it)")
      ->capture_default_str();
  render->add_flag(
      "--centre", ra->centre,
      "Keep the subject where it starts (the root's horizontal travel removed: a treadmill)");
  render
      ->add_option("--start", ra->start,
                   "A BVH file: the first frame to render (of the file's own frames)")
      ->capture_default_str();
  render
      ->add_option("--stride", ra->stride,
                   "A BVH file: render every Nth frame from --start (its rate divided by N)")
      ->capture_default_str();
  render->add_option("--out", ra->out, "Output folder")->required();
  render->add_flag("--quiet", ra->quiet, "No progress on stderr");
  render->callback([ra, &run] { run = [ra] { return runRender(*ra); }; });

  auto sa = std::make_shared<SheetArgs>();
  auto* sheet = studio->add_subcommand(
      "sheet", "Contact sheet PNG of a capture folder's views with its ground truth");
  sheet->add_option("dir", sa->dir, "Capture folder")->required();
  sheet->add_option("--out", sa->out, "Output PNG")->required();
  sheet->add_option("--frame", sa->frame, "Frame index")->capture_default_str();
  sheet->add_option("--tile-width", sa->tileWidth, "Width of each view in pixels")
      ->capture_default_str();
  sheet->add_option("--columns", sa->columns, "Views per row")->capture_default_str();
  sheet->add_option("--layer", sa->layer, "colour (camera images), mask or labels (ground truth)")
      ->capture_default_str();
  sheet->callback([sa, &run] { run = [sa] { return runSheet(*sa); }; });

  auto ba = std::make_shared<BagArgs>();
  auto* bagCmd = studio->add_subcommand("bag",
                                        "Write what modelcap-camera would publish (same "
                                        "parameters) into an MCAP bag, without a graph");
  bagCmd->add_option("--param", ba->params,
                     "Camera-node parameter name=value (see modelcap-camera --help)");
  bagCmd->add_option("--out", ba->out, "Output .mcap file")->required();
  bagCmd->add_option("--compression", ba->compression, "zstd, lz4 or none")->capture_default_str();
  bagCmd->callback([ba, &run] { run = [ba] { return runBag(*ba); }; });
}

}  // namespace modelcap::cli
