#include "modelcap/camera_node/camera_node.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "modelcap/camera/calibration_io.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node_args.hpp"
#include "modelcap/studio/capture_folder.hpp"

namespace modelcap {
namespace fs = std::filesystem;

namespace {

std::vector<std::string> splitList(const std::string& s) {
  std::vector<std::string> out;
  for (auto& p : split(s, ',')) {
    std::string t = trim(p);
    if (!t.empty()) out.push_back(t);
  }
  return out;
}

int64_t stampFor(int64_t index, double fps) {
  return static_cast<int64_t>(std::llround(static_cast<double>(index) * 1e9 / fps));
}

// --- studio ---------------------------------------------------------------------------------
class StudioSource : public FrameSource {
 public:
  // `views`: the rig's views to publish, in the rig's order (empty: all); an unknown name is
  // an error naming the rig's views.
  static Result<std::unique_ptr<FrameSource>> create(std::unique_ptr<Studio> s,
                                                     const std::vector<std::string>& views) {
    std::unique_ptr<StudioSource> out(new StudioSource(std::move(s)));
    const auto& all = out->studio_->cameras();
    std::vector<std::string> names;
    for (const auto& c : all) names.push_back(c.name);
    for (const auto& w : views)
      if (std::find(names.begin(), names.end(), w) == names.end())
        return notFound(
            str("views: the rig has no view '", w, "' (it has ", join(names, ", "), ")"));
    for (size_t i = 0; i < all.size(); ++i) {
      if (!views.empty() && std::find(views.begin(), views.end(), all[i].name) == views.end())
        continue;
      out->keep_.push_back(i);
      out->cams_.push_back(all[i]);
    }
    return std::unique_ptr<FrameSource>(std::move(out));
  }
  const std::vector<Camera>& cameras() const override { return cams_; }
  int frames() const override { return studio_->frames(); }
  double fps() const override { return studio_->fps(); }
  bool live() const override { return false; }
  const Studio* studio() const override { return studio_.get(); }
  Status read(int frame, bool, FrameSet* out) override {
    MC_RETURN_IF_ERROR(studio_->frame(frame, &gt_, true));
    if (keep_.size() != gt_.views.size()) {  // the selected views alone, in order
      std::vector<StudioView> views;
      for (size_t i : keep_) views.push_back(std::move(gt_.views[i]));
      gt_.views = std::move(views);
    }
    out->images.resize(gt_.views.size());
    for (size_t v = 0; v < gt_.views.size(); ++v) out->images[v] = gt_.views[v].render.colour;
    out->encoded.clear();
    out->groundtruth = &gt_;
    return Status::ok();
  }

 private:
  explicit StudioSource(std::unique_ptr<Studio> s) : studio_(std::move(s)) {}
  std::unique_ptr<Studio> studio_;
  std::vector<size_t> keep_;  // rig indices of the published views
  std::vector<Camera> cams_;
  StudioFrame gt_;
};

// --- capture folder ---------------------------------------------------------------------------
class FolderSource : public FrameSource {
 public:
  FolderSource(CaptureFolder f, double fps) : folder_(std::move(f)), fps_(fps) {}
  const std::vector<Camera>& cameras() const override { return folder_.cameras; }
  int frames() const override { return folder_.frames; }
  double fps() const override { return fps_; }
  bool live() const override { return false; }
  Status read(int frame, bool wantPng, FrameSet* out) override {
    const size_t n = folder_.cameras.size();
    out->images.assign(n, cv::Mat());
    out->encoded.assign(wantPng ? n : 0, std::string());
    for (size_t v = 0; v < n; ++v) {
      if (wantPng) {
        // Decoded too, so an unreadable image is an error here rather than downstream.
        auto img = readCaptureImage(folder_, static_cast<int>(v), frame);
        if (!img) return img.status();
        auto bytes = readCaptureImageBytes(folder_, static_cast<int>(v), frame);
        if (!bytes) return bytes.status();
        out->encoded[v] = std::move(*bytes);
      } else {
        auto img = readCaptureImage(folder_, static_cast<int>(v), frame);
        if (!img) return img.status();
        out->images[v] = std::move(*img);
      }
    }
    return Status::ok();
  }

 private:
  CaptureFolder folder_;
  double fps_;
};

// --- video files ------------------------------------------------------------------------------
class VideoSource : public FrameSource {
 public:
  static Result<std::unique_ptr<FrameSource>> open(const CameraNodeConfig& c) {
    const std::string calib = (fs::path(c.path) / "calibration.yaml").string();
    if (!fs::exists(calib)) return notFound(str(calib, ": missing calibration"));
    auto cams = readCalibration(calib);
    if (!cams) return cams.status();
    std::unique_ptr<VideoSource> s(new VideoSource());
    auto wanted = splitList(c.views);
    for (const auto& cam : *cams)
      if (wanted.empty() || std::find(wanted.begin(), wanted.end(), cam.name) != wanted.end())
        s->cams_.push_back(cam);
    for (const auto& w : wanted)
      if (std::none_of(s->cams_.begin(), s->cams_.end(),
                       [&](const Camera& k) { return k.name == w; }))
        return notFound(str(calib, ": no view '", w, "'"));
    s->fps_ = c.fps;
    for (const auto& cam : s->cams_) {
      std::string file;
      for (const char* ext : {".mp4", ".avi", ".mkv", ".mov"}) {
        const fs::path p = fs::path(c.path) / (cam.name + ext);
        if (fs::exists(p)) {
          file = p.string();
          break;
        }
      }
      if (file.empty())
        return notFound(str((fs::path(c.path) / cam.name).string(),
                            ".{mp4,avi,mkv,mov}: no video for view '", cam.name, "'"));
      auto cap = std::make_unique<cv::VideoCapture>(file);
      if (!cap->isOpened()) return notFound(str(file, ": cannot open the video"));
      const int n = static_cast<int>(cap->get(cv::CAP_PROP_FRAME_COUNT));
      if (n <= 0) return invalidArgument(str(file, ": no frames"));
      if (s->frames_ == 0)
        s->frames_ = n;
      else if (n != s->frames_)
        return invalidArgument(str(file, ": ", n, " frames but ", s->files_[0], " has ", s->frames_,
                                   " (mismatched frame counts)"));
      const double f = cap->get(cv::CAP_PROP_FPS);
      if (f > 0 && std::isfinite(f)) s->fps_ = f;
      s->files_.push_back(file);
      s->caps_.push_back(std::move(cap));
    }
    return std::unique_ptr<FrameSource>(std::move(s));
  }
  const std::vector<Camera>& cameras() const override { return cams_; }
  int frames() const override { return frames_; }
  double fps() const override { return fps_; }
  bool live() const override { return false; }
  Status read(int frame, bool, FrameSet* out) override {
    out->images.resize(caps_.size());
    out->encoded.clear();
    for (size_t v = 0; v < caps_.size(); ++v) {
      if (frame != next_) caps_[v]->set(cv::CAP_PROP_POS_FRAMES, frame);
      if (!caps_[v]->read(out->images[v]) || out->images[v].empty())
        return dataLoss(str(files_[v], ": cannot read frame ", frame));
      if (out->images[v].cols != cams_[v].width || out->images[v].rows != cams_[v].height)
        return invalidArgument(str(files_[v], ": frame is ", out->images[v].cols, "x",
                                   out->images[v].rows, ", calibration says ", cams_[v].width, "x",
                                   cams_[v].height));
    }
    next_ = frame + 1;
    return Status::ok();
  }

 private:
  std::vector<Camera> cams_;
  std::vector<std::string> files_;
  std::vector<std::unique_ptr<cv::VideoCapture>> caps_;
  int frames_ = 0;
  int next_ = 0;
  double fps_ = 25;
};

// --- live devices -----------------------------------------------------------------------------
class DeviceSource : public FrameSource {
 public:
  static Result<std::unique_ptr<FrameSource>> open(const CameraNodeConfig& c) {
    if (c.path.empty())
      return invalidArgument("source=device needs path=<calibration.yaml> of the devices");
    if (!fs::exists(c.path)) return notFound(str(c.path, ": missing calibration"));
    auto cams = readCalibration(c.path);
    if (!cams) return cams.status();
    auto entries = splitList(c.views);
    if (entries.empty())
      return invalidArgument("source=device needs views=<view>=<device>,... (e.g. front=0)");
    std::unique_ptr<DeviceSource> s(new DeviceSource());
    for (const auto& e : entries) {
      auto eq = e.find('=');
      if (eq == std::string::npos)
        return invalidArgument(str("views: '", e, "': expected view=device"));
      const std::string view = e.substr(0, eq), dev = e.substr(eq + 1);
      auto it =
          std::find_if(cams->begin(), cams->end(), [&](const Camera& k) { return k.name == view; });
      if (it == cams->end()) return notFound(str(c.path, ": no view '", view, "'"));
      auto idx = parseInt(dev);
      if (!idx && !fs::exists(dev))
        return unavailable(str("device '", dev, "' for view '", view, "' does not exist"));
      auto cap = std::make_unique<cv::VideoCapture>();
      if (idx)
        cap->open(static_cast<int>(*idx));
      else
        cap->open(dev);
      if (!cap->isOpened())
        return unavailable(str("device '", dev, "' for view '", view, "' cannot be opened"));
      cap->set(cv::CAP_PROP_FRAME_WIDTH, it->width);
      cap->set(cv::CAP_PROP_FRAME_HEIGHT, it->height);
      s->cams_.push_back(*it);
      s->devices_.push_back(dev);
      s->caps_.push_back(std::move(cap));
    }
    return std::unique_ptr<FrameSource>(std::move(s));
  }
  const std::vector<Camera>& cameras() const override { return cams_; }
  int frames() const override { return -1; }
  double fps() const override { return 0; }
  bool live() const override { return true; }
  Status read(int, bool, FrameSet* out) override {
    out->images.resize(caps_.size());
    out->encoded.clear();
    // Grab all first, then retrieve, so the views are as close in time as the devices allow.
    for (size_t v = 0; v < caps_.size(); ++v)
      if (!caps_[v]->grab())
        return unavailable(
            str("device '", devices_[v], "' (view '", cams_[v].name, "'): grab failed"));
    for (size_t v = 0; v < caps_.size(); ++v) {
      if (!caps_[v]->retrieve(out->images[v]) || out->images[v].empty())
        return unavailable(str("device '", devices_[v], "': no image"));
      if (out->images[v].cols != cams_[v].width || out->images[v].rows != cams_[v].height)
        return invalidArgument(str("device '", devices_[v], "': delivers ", out->images[v].cols,
                                   "x", out->images[v].rows, ", calibration says ", cams_[v].width,
                                   "x", cams_[v].height));
    }
    return Status::ok();
  }

 private:
  std::vector<Camera> cams_;
  std::vector<std::string> devices_;
  std::vector<std::unique_ptr<cv::VideoCapture>> caps_;
};

void fillPoint(msgs::GroundTruthPoint* p, const std::string& name, const Eigen::Vector3d& x,
               const ViewPoint* vp) {
  p->set_name(name);
  for (int i = 0; i < 3; ++i) p->add_position(x[i]);
  if (vp) {
    p->set_u(vp->pixel.x());
    p->set_v(vp->pixel.y());
    p->set_depth(vp->depth);
    p->set_in_image(vp->inImage);
    p->set_visible(vp->visible);
    p->set_on_mask(vp->onMask);
  }
}

void addMatrix(google::protobuf::RepeatedField<double>* f, const Eigen::Matrix3d& m) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) f->Add(m(r, c));
}

}  // namespace

Status CameraNodeConfig::validate() const {
  if (source != "studio" && source != "folder" && source != "video" && source != "device")
    return invalidArgument(str("source '", source, "': expected studio, folder, video or device"));
  if ((source == "folder" || source == "video") && path.empty())
    return invalidArgument(str("source=", source, " needs path=<folder>"));
  if (encoding != "raw" && encoding != "png" && encoding != "jpeg")
    return invalidArgument(str("encoding '", encoding, "': expected raw, png or jpeg"));
  if (rateHz < 0 || !std::isfinite(rateHz)) return invalidArgument("rate_hz must be >= 0");
  if (!(fps > 0)) return invalidArgument("fps must be > 0");
  if (frames < 0) return invalidArgument("frames must be >= 0");
  if (jpegQuality < 1 || jpegQuality > 100) return invalidArgument("jpeg_quality must be 1..100");
  return Status::ok();
}

CameraNodeConfig declareCameraParams(ParamSet& p) {
  CameraNodeConfig c;
  c.source = p.declare("source", c.source, "studio | folder | video | device");
  c.path = p.declare("path", c.path,
                     "folder: capture folder; video: folder with calibration.yaml + <view>.mp4; "
                     "device: calibration.yaml");
  c.views = join(p.declare("views", splitList(c.views),
                           "views (empty = all): front,left or [front, left]; device: "
                           "view=index|path,..."),
                 ",");
  c.rateHz = p.declare("rate_hz", c.rateHz, "frame sets per second (0 = as fast as possible)");
  c.fps = p.declare("fps", c.fps,
                    "stamp rate: stamp = frame / fps (studio, folder; video: the file's)");
  c.loop = p.declare("loop", c.loop, "start again after the last frame");
  c.encoding = p.declare("encoding", c.encoding, "image encoding: raw (bgr8) | png | jpeg");
  c.jpegQuality = p.declare("jpeg_quality", c.jpegQuality, "JPEG quality 1..100");
  c.frames =
      p.declare("frames", c.frames, "studio: clip length (0 = default); others: limit (0 = all)");
  c.subject = p.declare("subject", c.subject, "studio: subject seed");
  c.subjectModel = p.declare("subject_model", c.subjectModel,
                             "studio: body (parametric person) | ellipsoids (quick)");
  c.motion =
      p.declare("motion", c.motion, "studio: still | arm-raise | walk | run | jump | FILE.bvh");
  c.realism = p.declare("realism", c.realism, "studio: clean | studio | harsh");
  c.size = p.declare("size", c.size, "studio: image size WIDTHxHEIGHT");
  c.rig = p.declare("rig", c.rig, "studio: orthogonal4 | ringN");
  c.groundtruth = p.declare("groundtruth", c.groundtruth, "studio: publish groundtruth/... topics");
  c.waitForSubscribers = p.declare(
      "wait_for_subscribers", c.waitForSubscribers,
      "before the first frame, wait until the image topics have this many subscribers in total");
  c.waitTimeoutS = p.declare("wait_timeout_s", c.waitTimeoutS, "bound of that wait, seconds");
  c.hold = p.declare("hold", c.hold, "keep running after the last frame (latched topics stay up)");
  return c;
}

Result<std::unique_ptr<FrameSource>> openFrameSource(const CameraNodeConfig& c) {
  MC_RETURN_IF_ERROR(c.validate());
  if (c.source == "studio") {
    StudioOptions o;
    o.subjectSeed = static_cast<uint64_t>(c.subject);
    o.subjectModel = c.subjectModel;
    o.rig = c.rig;
    MC_RETURN_IF_ERROR(parseImageSize(c.size, &o.width, &o.height));
    o.motion = c.motion;
    o.frames = c.frames;
    o.fps = c.fps;
    o.realism = c.realism;
    auto st = Studio::create(o);
    if (!st) return st.status();
    return StudioSource::create(std::move(*st), splitList(c.views));
  }
  if (c.source == "folder") {
    CaptureOpenOptions o;
    o.views = splitList(c.views);
    auto f = openCaptureFolder(c.path, o);
    if (!f) return f.status();
    if (c.frames > 0) f->frames = std::min(f->frames, c.frames);
    return std::unique_ptr<FrameSource>(new FolderSource(std::move(*f), c.fps));
  }
  if (c.source == "video") return VideoSource::open(c);
  return DeviceSource::open(c);
}

msgs::CameraCalibration toCalibrationMsg(const Camera& cam) {
  msgs::CameraCalibration m;
  m.mutable_header()->set_frame_id(cam.name);
  m.set_name(cam.name);
  m.set_width(static_cast<uint32_t>(cam.width));
  m.set_height(static_cast<uint32_t>(cam.height));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      m.add_k(cam.K(r, c));
      m.add_r(cam.R(r, c));
    }
  for (Eigen::Index i = 0; i < cam.dist.size(); ++i) m.add_dist(cam.dist[i]);
  for (int i = 0; i < 3; ++i) m.add_t(cam.t[i]);
  return m;
}

Result<Camera> fromCalibrationMsg(const msgs::CameraCalibration& m) {
  if (m.k_size() != 9 || m.r_size() != 9 || m.t_size() != 3)
    return invalidArgument(str("calibration '", m.name(), "': K, R need 9 values and t 3"));
  Camera c;
  c.name = m.name();
  c.width = static_cast<int>(m.width());
  c.height = static_cast<int>(m.height());
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) {
      c.K(r, k) = m.k(r * 3 + k);
      c.R(r, k) = m.r(r * 3 + k);
    }
  c.dist.resize(m.dist_size());
  for (int i = 0; i < m.dist_size(); ++i) c.dist[i] = m.dist(i);
  for (int i = 0; i < 3; ++i) c.t[i] = m.t(i);
  MC_RETURN_IF_ERROR(c.validate());
  return c;
}

Status toImageMsg(const cv::Mat& img, const std::string& encoding, int jpegQuality,
                  msgs::Image* out) {
  out->set_width(static_cast<uint32_t>(img.cols));
  out->set_height(static_cast<uint32_t>(img.rows));
  if (encoding == "raw") {
    if (img.type() == CV_8UC3)
      out->set_encoding("bgr8");
    else if (img.type() == CV_8UC1)
      out->set_encoding("mono8");
    else
      return invalidArgument("toImageMsg: expected CV_8UC3 or CV_8UC1");
    out->set_step(static_cast<uint32_t>(img.cols * img.channels()));
    std::string* d = out->mutable_data();
    d->resize(static_cast<size_t>(img.rows) * out->step());
    for (int r = 0; r < img.rows; ++r)
      std::memcpy(d->data() + static_cast<size_t>(r) * out->step(), img.ptr(r), out->step());
    return Status::ok();
  }
  std::vector<uchar> buf;
  std::vector<int> params;
  if (encoding == "png")
    params = {cv::IMWRITE_PNG_COMPRESSION, 6};
  else if (encoding == "jpeg")
    params = {cv::IMWRITE_JPEG_QUALITY, jpegQuality};
  else
    return invalidArgument(str("encoding '", encoding, "': expected raw, png or jpeg"));
  if (!cv::imencode(encoding == "png" ? ".png" : ".jpg", img, buf, params))
    return internalError(str("cannot encode ", encoding));
  out->set_encoding(encoding);
  out->set_step(0);
  out->set_data(std::string(buf.begin(), buf.end()));
  return Status::ok();
}

Result<cv::Mat> fromImageMsg(const msgs::Image& m) {
  const int w = static_cast<int>(m.width()), h = static_cast<int>(m.height());
  if (m.encoding() == "bgr8" || m.encoding() == "rgb8" || m.encoding() == "mono8") {
    const int ch = m.encoding() == "mono8" ? 1 : 3;
    if (m.step() < static_cast<uint32_t>(w * ch) ||
        m.data().size() < static_cast<size_t>(h) * m.step())
      return invalidArgument("image: data shorter than height * step");
    cv::Mat view(h, w, ch == 1 ? CV_8UC1 : CV_8UC3, const_cast<char*>(m.data().data()), m.step());
    cv::Mat out = view.clone();
    if (m.encoding() == "rgb8") cv::cvtColor(out, out, cv::COLOR_RGB2BGR);
    return out;
  }
  if (m.encoding() == "png" || m.encoding() == "jpeg") {
    cv::Mat buf(1, static_cast<int>(m.data().size()), CV_8U, const_cast<char*>(m.data().data()));
    cv::Mat out = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
    if (out.empty()) return dataLoss(str("image: cannot decode ", m.encoding()));
    return out;
  }
  return invalidArgument(str("image: unsupported encoding '", m.encoding(), "'"));
}

namespace {
msgs::Header header(const FrameSet& set, const std::string& frameId) {
  msgs::Header h;
  h.set_stamp_ns(set.stampNs);
  h.set_seq(static_cast<uint64_t>(set.index));
  h.set_frame_id(frameId);
  return h;
}
bool withGroundTruth(const FrameSource& source, const CameraNodeConfig& config) {
  return config.groundtruth && source.studio() != nullptr;
}
bool passPng(const CameraNodeConfig& config) {
  return config.encoding == "png" && config.source == "folder";
}
}  // namespace

std::vector<TopicMessage> latchedMessages(const FrameSource& source,
                                          const CameraNodeConfig& config) {
  std::vector<TopicMessage> out;
  for (const auto& cam : source.cameras())
    out.push_back({str("camera/", cam.name, "/calibration"),
                   std::make_shared<msgs::CameraCalibration>(toCalibrationMsg(cam)), 0});
  if (withGroundTruth(source, config)) {
    const Studio& st = *source.studio();
    auto s = std::make_shared<msgs::GroundTruthSubject>();
    s->mutable_header()->set_frame_id("world");
    s->set_seed(st.subject().seed);
    const Skeleton& sk = st.model().skeleton();
    for (int j = 0; j < sk.size(); ++j) {
      auto* e = s->add_joints();
      e->set_name(sk.joint(j).name);
      e->set_segment(sk.joint(j).segment);
      e->set_parent(sk.joint(j).parent);
      for (int i = 0; i < 3; ++i) e->add_center(sk.joint(j).center[i]);
    }
    for (const auto& l : partLabelTable(sk)) {
      auto* e = s->add_labels();
      e->set_id(static_cast<uint32_t>(l.id));
      e->set_segment(l.segment);
      e->set_joint(l.joint);
    }
    for (const auto& l : st.subject().landmarks) s->add_landmark_names(l.name);
    out.push_back({"groundtruth/subject", s, 0});
  }
  return out;
}

Result<bool> readFrameSet(FrameSource& source, const CameraNodeConfig& config, int64_t index,
                          int64_t liveStampNs, FrameSet* set) {
  const int n = source.frames();
  set->index = index;
  set->sourceFrame = 0;
  if (n >= 0) {
    if (index >= n && !config.loop) return false;
    set->sourceFrame = static_cast<int>(index % n);
  }
  MC_RETURN_IF_ERROR(source.read(set->sourceFrame, passPng(config), set));
  set->stampNs = source.live() ? liveStampNs : stampFor(index, source.fps());
  return true;
}

Status frameMessages(const FrameSource& source, const CameraNodeConfig& config, const FrameSet& set,
                     std::vector<TopicMessage>* out) {
  out->clear();
  const auto& cams = source.cameras();
  for (size_t v = 0; v < cams.size(); ++v) {
    auto msg = std::make_shared<msgs::Image>();
    if (passPng(config)) {
      msg->set_width(static_cast<uint32_t>(cams[v].width));
      msg->set_height(static_cast<uint32_t>(cams[v].height));
      msg->set_encoding("png");
      msg->set_data(set.encoded[v]);
    } else {
      MC_RETURN_IF_ERROR(toImageMsg(set.images[v], config.encoding, config.jpegQuality, msg.get()));
    }
    *msg->mutable_header() = header(set, cams[v].name);
    out->push_back({str("camera/", cams[v].name, "/image"), msg, set.stampNs});
  }
  if (!set.groundtruth || !withGroundTruth(source, config)) return Status::ok();
  const StudioFrame& f = *set.groundtruth;
  const Studio& st = *source.studio();
  const Skeleton& sk = st.model().skeleton();
  const auto& lms = st.subject().landmarks;
  auto pose = std::make_shared<msgs::GroundTruthPose>();
  *pose->mutable_header() = header(set, "world");
  for (int j = 0; j < sk.size(); ++j) {
    auto* e = pose->add_joints();
    e->set_name(sk.joint(j).name);
    for (int i = 0; i < 3; ++i) e->add_position(f.jointPositions[static_cast<size_t>(j)][i]);
    addMatrix(e->mutable_rotation(), f.localRotations[static_cast<size_t>(j)]);
    addMatrix(e->mutable_segment_rotation(), f.segmentRotations[static_cast<size_t>(j)]);
  }
  for (size_t i = 0; i < lms.size(); ++i)
    fillPoint(pose->add_landmarks(), lms[i].name, f.landmarks[i], nullptr);
  out->push_back({"groundtruth/pose", pose, set.stampNs});
  const std::string maskEncoding = config.encoding == "raw" ? "raw" : "png";
  for (size_t v = 0; v < f.views.size(); ++v) {
    const StudioView& view = f.views[v];
    const std::string& name = cams[v].name;
    auto m = std::make_shared<msgs::Image>();
    MC_RETURN_IF_ERROR(toImageMsg(view.render.mask, maskEncoding, 0, m.get()));
    *m->mutable_header() = header(set, name);
    out->push_back({str("groundtruth/", name, "/mask"), m, set.stampNs});
    auto l = std::make_shared<msgs::Image>();
    MC_RETURN_IF_ERROR(toImageMsg(view.render.labels, maskEncoding, 0, l.get()));
    *l->mutable_header() = header(set, name);
    out->push_back({str("groundtruth/", name, "/labels"), l, set.stampNs});
    auto gv = std::make_shared<msgs::GroundTruthView>();
    *gv->mutable_header() = header(set, name);
    for (size_t i = 0; i < lms.size(); ++i)
      fillPoint(gv->add_landmarks(), lms[i].name, f.landmarks[i], &view.landmarks[i]);
    for (int j = 0; j < sk.size(); ++j)
      fillPoint(gv->add_joints(), sk.joint(j).name, f.jointPositions[static_cast<size_t>(j)],
                &view.joints[static_cast<size_t>(j)]);
    out->push_back({str("groundtruth/", name, "/landmarks"), gv, set.stampNs});
  }
  return Status::ok();
}

CameraPublisher::~CameraPublisher() = default;

const std::vector<Camera>& CameraPublisher::cameras() const {
  return source_->cameras();
}

Result<std::unique_ptr<CameraPublisher>> CameraPublisher::create(Node& node,
                                                                 const CameraNodeConfig& config) {
  std::unique_ptr<CameraPublisher> p(new CameraPublisher(node, config));
  auto src = openFrameSource(config);
  if (!src) return src.status();
  p->source_ = std::move(*src);
  MC_RETURN_IF_ERROR(p->advertise());
  return p;
}

template <typename T>
Status CameraPublisher::advertiseOne(const std::string& topic, QoS qos) {
  auto pub = node_.advertise<T>(topic, qos);
  if (!pub) return pub.status();
  publishers_[topic] = *pub;
  return Status::ok();
}

Status CameraPublisher::advertise() {
  const QoS imageQos = source_->live() ? QoS::bestEffort(4) : QoS::reliable();
  for (const auto& cam : source_->cameras()) {
    const std::string topic = str("camera/", cam.name, "/image");
    MC_RETURN_IF_ERROR(advertiseOne<msgs::Image>(topic, imageQos));
    imagePublishers_.push_back(publishers_[topic]);
    MC_RETURN_IF_ERROR(advertiseOne<msgs::CameraCalibration>(
        str("camera/", cam.name, "/calibration"), QoS::latched(1)));
    if (withGroundTruth(*source_, config_)) {
      MC_RETURN_IF_ERROR(
          advertiseOne<msgs::Image>(str("groundtruth/", cam.name, "/mask"), QoS::reliable()));
      MC_RETURN_IF_ERROR(
          advertiseOne<msgs::Image>(str("groundtruth/", cam.name, "/labels"), QoS::reliable()));
      MC_RETURN_IF_ERROR(advertiseOne<msgs::GroundTruthView>(
          str("groundtruth/", cam.name, "/landmarks"), QoS::reliable()));
    }
  }
  if (withGroundTruth(*source_, config_)) {
    MC_RETURN_IF_ERROR(advertiseOne<msgs::GroundTruthPose>("groundtruth/pose", QoS::reliable()));
    MC_RETURN_IF_ERROR(
        advertiseOne<msgs::GroundTruthSubject>("groundtruth/subject", QoS::latched(1)));
  }
  for (const auto& m : latchedMessages(*source_, config_))
    MC_RETURN_IF_ERROR(publishers_[m.topic].publish(*m.message));
  return Status::ok();
}

Result<bool> CameraPublisher::publishNext() {
  FrameSet set;
  auto more = readFrameSet(*source_, config_, next_, source_->live() ? node_.now() : 0, &set);
  if (!more || !*more) return more;
  std::vector<TopicMessage> msgs;
  MC_RETURN_IF_ERROR(frameMessages(*source_, config_, set, &msgs));
  for (const auto& m : msgs) {
    auto s = publishers_.at(m.topic).publish(*m.message);
    // Best effort (live): a full queue is not an error.
    if (!s.isOk() && !source_->live()) return s;
  }
  ++next_;
  ++published_;
  return true;
}

Status CameraPublisher::run() {
  using Clock = std::chrono::steady_clock;
  if (config_.waitForSubscribers > 0) {
    const size_t want = static_cast<size_t>(config_.waitForSubscribers);
    const bool ok = node_.spinUntil(
        [&] {
          size_t n = 0;
          for (const auto& p : imagePublishers_) n += p.connectedSubscribers();
          return n >= want;
        },
        static_cast<int>(config_.waitTimeoutS * 1000));
    if (!ok)
      node_.warn(str("starting without ", want, " image subscriber(s) after ", config_.waitTimeoutS,
                     " s"));
  }
  const auto period = config_.rateHz > 0
                          ? std::chrono::nanoseconds(static_cast<int64_t>(1e9 / config_.rateHz))
                          : std::chrono::nanoseconds(0);
  auto due = Clock::now();
  while (node_.ok() && !Node::signalled()) {
    auto more = publishNext();
    if (!more) return more.status();
    if (!*more) break;
    if (period.count() > 0) {
      due += period;
      while (node_.ok() && Clock::now() < due) {
        const auto left =
            std::chrono::duration_cast<std::chrono::milliseconds>(due - Clock::now()).count();
        node_.spinOnce(static_cast<int>(std::max<int64_t>(0, left)));
      }
      // Fell far behind (slow rendering): do not burst to catch up.
      if (Clock::now() > due + 4 * period) due = Clock::now();
    } else {
      node_.spinOnce(0);
    }
  }
  node_.info(
      str("published ", published_, " frame set(s) of ", source_->cameras().size(), " view(s)"));
  if (config_.hold) node_.spin();
  return Status::ok();
}

int runCameraNodeMain(int argc, char** argv) {
  NodeArgs args(
      "camera",
      "Publishes synchronised frame sets of calibrated views (camera/<view>/image, latched "
      "camera/<view>/calibration) from the synthetic studio (with groundtruth/...), a capture "
      "folder, video files or devices.",
      argc, argv);
  CameraNodeConfig config = declareCameraParams(args.params());
  if (auto exit = args.finish()) return *exit;
  if (auto s = config.validate(); !s.isOk()) {
    std::fprintf(stderr, "modelcap-camera: %s\n", s.message().c_str());
    return 2;
  }
  // Open the source before joining the graph, so a bad folder or device fails fast.
  Node node(args.nodeOptions());
  auto pub = CameraPublisher::create(node, config);
  if (!pub) {
    node.error(pub.status().message());
    std::fprintf(stderr, "modelcap-camera: %s\n", pub.status().message().c_str());
    return 1;
  }
  node.info(str("source ", config.source, (config.path.empty() ? "" : " " + config.path), ": ",
                (*pub)->cameras().size(), " view(s)"));
  auto s = (*pub)->run();
  if (!s.isOk()) {
    node.error(s.message());
    std::fprintf(stderr, "modelcap-camera: %s\n", s.message().c_str());
    return 1;
  }
  return 0;
}

}  // namespace modelcap
