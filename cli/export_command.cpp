// `modelcap export`: the avatar and a motion as glTF, VRML H-Anim, BVH or OBJ (docs/export.md).
#include <cstdio>
#include <memory>

#include "commands.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/export/export.hpp"

namespace modelcap::cli {
namespace {

struct ExportArgs {
  std::vector<std::string> avatars;  // one avatar, or "scene" and several
  std::string format;
  std::string out;
  std::string motion;
  int frames = 100;
  double fps = 25.0;
};

// `export scene A.binpb B.binpb ... --motion walk --out catwalk.glb|.wrl`: the paper's Fig. 4.
int runScene(const ExportArgs& a) {
  std::vector<Avatar> avatars;
  for (size_t i = 1; i < a.avatars.size(); ++i) {
    auto av = readAvatarFile(a.avatars[i]);
    if (!av) return fail(av.status().message());
    if (Status s = checkExportable(*av); !s.isOk())
      return fail(str(a.avatars[i], ": ", s.message()));
    avatars.push_back(std::move(*av));
  }
  if (avatars.empty()) return fail("export scene: give one or more avatar.binpb files");
  const std::string motion = a.motion.empty() ? "walk" : a.motion;
  std::vector<JointAnimation> anims;
  for (const auto& av : avatars) {
    const KinematicModel model = avatarModel(av);
    auto clip = loadMotion(model, motion, a.frames, a.fps);
    if (!clip) return fail(clip.status().message());
    anims.push_back(sampleAnimation(model, *clip));
  }
  const auto offsets = catwalkOffsets(static_cast<int>(avatars.size()));
  std::vector<SceneAvatar> scene;
  for (size_t i = 0; i < avatars.size(); ++i) scene.push_back({&avatars[i], &anims[i], offsets[i]});
  if (Status s = writeScene(a.out, scene); !s.isOk()) return fail(s.message());
  std::printf("wrote %s (%zu avatars, %s, %d frames)\n", a.out.c_str(), avatars.size(),
              motion.c_str(), anims.front().frames());
  return 0;
}

int runExport(const ExportArgs& a) {
  if (!a.avatars.empty() && a.avatars.front() == "scene") return runScene(a);
  if (a.avatars.size() != 1) {
    return fail(
        "give one avatar.binpb (or 'scene' and several: modelcap export scene A B C --out "
        "catwalk.glb)");
  }
  std::string format = a.format;
  if (format.empty()) {
    for (const char* f : {"glb", "wrl", "bvh", "obj", "html"}) {
      if (endsWith(a.out, std::string(".") + f)) format = f;
    }
    if (format.empty())
      return fail(str("--out ", a.out, ": say --format glb|wrl|bvh|obj|html, or end the name so"));
  }
  if (format != "glb" && format != "wrl" && format != "bvh" && format != "obj" &&
      format != "html") {
    return fail(str("--format ", format, ": give glb, wrl, bvh, obj or html"));
  }
  if (a.frames < 1) return fail(str("--frames ", a.frames, ": give 1 or more"));
  if (!(a.fps > 0 && a.fps <= 1000))
    return fail(str("--fps ", a.fps, ": give a rate in (0, 1000]"));
  const std::string& path = a.avatars.front();
  auto avatar = readAvatarFile(path);
  if (!avatar) return fail(avatar.status().message());
  if (Status s = checkExportable(*avatar); !s.isOk()) return fail(str(path, ": ", s.message()));
  const KinematicModel model = avatarModel(*avatar);
  std::optional<MotionClip> clip;
  if (!a.motion.empty()) {
    auto m = loadMotion(model, a.motion, a.frames, a.fps);
    if (!m) return fail(m.status().message());
    clip = std::move(*m);
  }
  if (format == "bvh" && !clip)
    return fail("a BVH file is a motion: give --motion (walk, run, jump, arm-raise or FILE.bvh)");
  std::optional<JointAnimation> anim;
  if (clip) anim = sampleAnimation(model, *clip);
  Status s;
  if (format == "glb") {
    s = writeGlb(a.out, *avatar, anim ? &*anim : nullptr);
  } else if (format == "wrl") {
    s = writeVrml(a.out, *avatar, anim ? &*anim : nullptr);
  } else if (format == "html") {
    s = writeHtmlViewer(a.out, *avatar, anim ? &*anim : nullptr);
  } else if (format == "bvh") {
    s = writeAvatarBvh(a.out, model, *clip);
  } else {
    if (clip)
      std::fprintf(stderr, "modelcap: an OBJ holds the rest pose only; --motion is not used\n");
    s = writeAvatarObj(a.out, *avatar);
  }
  if (!s.isOk()) return fail(s.message());
  const bool animated = clip && format != "obj";
  std::printf("wrote %s (%s%s)\n", a.out.c_str(), format.c_str(),
              animated ? str(", ", clip->frames.size(), " frames at ", clip->fps, " fps").c_str()
                       : ", rest pose");
  return 0;
}

}  // namespace

void addExportCommand(CLI::App& app, Globals& /*g*/, Runner& run) {
  auto a = std::make_shared<ExportArgs>();
  auto* e = app.add_subcommand(
      "export",
      "Write an avatar (avatar.binpb) and a motion as glTF 2.0 binary (.glb: skinned, textured, "
      "animated), VRML97 H-Anim 1.1 (.wrl), BVH or OBJ; see docs/export.md");
  e->add_option("avatar", a->avatars,
                "avatar.binpb written by 'modelcap avatar build'; or 'scene' and several of them "
                "(the paper's Fig. 4: the avatars walking one behind another, .glb or .wrl)")
      ->required();
  e->add_option("--out", a->out, "Output file (written through a temporary name)")->required();
  e->add_option("--format", a->format, "glb, wrl, bvh, obj or html (default: from the --out name)");
  e->add_option("--motion", a->motion,
                "walk, run, jump, arm-raise, a .bvh file (retargeted) or a recording of /pose "
                "(.mcap, e.g. poses.mcap from 'modelcap track')");
  e->add_option("--frames", a->frames, "Frames of a procedural motion (or the first of a BVH)")
      ->capture_default_str();
  e->add_option("--fps", a->fps, "Frame rate of a procedural motion")->capture_default_str();
  e->callback([a, &run] { run = [a] { return runExport(*a); }; });
}

}  // namespace modelcap::cli
