// modelcap-camera (DESIGN.md "camera"): publishes synchronised frame sets of N calibrated
// views from the synthetic studio, a capture folder, video files or live devices.
//
// Topics (relative, so a launch-file group prefixes them):
//   camera/<view>/image          modelcap.msgs.Image, one per view per frame set, all views
//                                with the same header.stamp_ns and header.seq (frame index)
//   camera/<view>/calibration    modelcap.msgs.CameraCalibration, latched
//   groundtruth/pose             modelcap.msgs.GroundTruthPose        (studio only)
//   groundtruth/<view>/landmarks modelcap.msgs.GroundTruthView        (studio only)
//   groundtruth/<view>/mask      modelcap.msgs.Image mono8 0/255      (studio only)
//   groundtruth/<view>/labels    modelcap.msgs.Image mono8 part ids   (studio only)
//   groundtruth/subject          modelcap.msgs.GroundTruthSubject, latched (studio only)
// Stamps: frame index / fps in ns from a start time 0 for studio, folder and video sources (a
// replay is deterministic; with loop the index keeps counting); node.now() for devices.
// QoS: best effort for device streams, reliable otherwise.
#pragma once

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "groundtruth.pb.h"
#include "image.pb.h"
#include "modelcap/camera/camera.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/params.hpp"
#include "modelcap/studio/studio.hpp"

namespace modelcap {

struct CameraNodeConfig {
  std::string source = "studio";  // studio | folder | video | device
  // folder: the capture folder; video: a folder with calibration.yaml and <view>.<mp4|avi|
  // mkv|mov>; device: the calibration.yaml of the devices; studio: unused.
  std::string path;
  // Comma-separated view names (empty = all of the calibration). device: "view=device,...",
  // device = an index (0) or a path (/dev/video0).
  std::string views;
  double rateHz = 25.0;  // frame sets per second; 0 = as fast as the subscribers take them
  double fps = 25.0;     // stamp rate of studio/folder sources (video: the file's when known)
  bool loop = false;     // start again after the last frame (stamps keep increasing)
  std::string encoding = "raw";  // raw (bgr8) | png | jpeg
  int jpegQuality = 90;
  int frames = 0;  // studio: clip length (0 = the motion's default); others: limit (0 = all)
  // Studio.
  int64_t subject = 1;
  std::string subjectModel = "body";  // body | ellipsoids
  std::string motion = "still";
  std::string realism = "clean";
  std::string size = "640x480";
  std::string rig = "orthogonal4";
  bool groundtruth = true;
  // Before the first frame, wait until this many subscribers are connected to the image
  // topics in total (e.g. the number of views for one recorder; bounded by waitTimeoutS);
  // 0 = start at once.
  int waitForSubscribers = 0;
  double waitTimeoutS = 10.0;
  bool hold = false;  // keep running (latched topics stay available) after the last frame

  Status validate() const;
};

// Declares the node's parameters (with their --help descriptions) into `params`.
CameraNodeConfig declareCameraParams(ParamSet& params);

// One synchronised frame set from a source.
struct FrameSet {
  int64_t index = 0;    // frame index in the stream (keeps counting when looping)
  int sourceFrame = 0;  // frame within the source
  int64_t stampNs = 0;
  std::vector<cv::Mat> images;       // per view, CV_8UC3 BGR (empty when `encoded` is set)
  std::vector<std::string> encoded;  // per view, PNG file bytes (folder sources, png encoding)
  const StudioFrame* groundtruth = nullptr;  // studio only
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const std::vector<Camera>& cameras() const = 0;
  virtual int frames() const = 0;  // -1: endless (devices)
  virtual double fps() const = 0;
  virtual bool live() const = 0;
  // Reads source frame `frame` (sequential or 0 for video) into `out` (images or encoded).
  virtual Status read(int frame, bool wantPng, FrameSet* out) = 0;
  virtual const Studio* studio() const { return nullptr; }
};

// The source the configuration names; fails with a message naming the file or device.
Result<std::unique_ptr<FrameSource>> openFrameSource(const CameraNodeConfig& config);

// Message conversions.
msgs::CameraCalibration toCalibrationMsg(const Camera& camera);
Result<Camera> fromCalibrationMsg(const msgs::CameraCalibration& msg);
// Encodes a BGR image as `encoding` (raw -> bgr8, png, jpeg).
Status toImageMsg(const cv::Mat& bgr, const std::string& encoding, int jpegQuality,
                  msgs::Image* out);
// Decodes any Image the node publishes back to BGR (mono8 -> CV_8U).
Result<cv::Mat> fromImageMsg(const msgs::Image& msg);

// One message of the node's output: the topic (relative) and the message.
struct TopicMessage {
  std::string topic;
  std::shared_ptr<google::protobuf::Message> message;
  int64_t stampNs = 0;
};

// The latched messages: per view camera/<view>/calibration, and groundtruth/subject (studio
// with ground truth).
std::vector<TopicMessage> latchedMessages(const FrameSource& source,
                                          const CameraNodeConfig& config);
// The messages of one frame set in publishing order: camera/<view>/image per view, then the
// ground truth (studio). `set` comes from source.read(); stamps and seq are taken from it.
Status frameMessages(const FrameSource& source, const CameraNodeConfig& config, const FrameSet& set,
                     std::vector<TopicMessage>* out);
// Reads frame set `index` of the stream (wrapping when looping) with its stamp; false at the end.
Result<bool> readFrameSet(FrameSource& source, const CameraNodeConfig& config, int64_t index,
                          int64_t liveStampNs, FrameSet* set);

// The node's publishing logic, driven by run() or by calling publishNext() from a test.
class CameraPublisher {
 public:
  static Result<std::unique_ptr<CameraPublisher>> create(Node& node,
                                                         const CameraNodeConfig& config);
  ~CameraPublisher();

  const std::vector<Camera>& cameras() const;
  // Publishes the next frame set; false when the source has ended (and loop is off).
  Result<bool> publishNext();
  int64_t published() const { return published_; }
  // Waits for subscribers (config), then publishes at rateHz until the end (or forever when
  // looping / holding) or shutdown; returns the first error.
  Status run();

 private:
  CameraPublisher(Node& node, CameraNodeConfig config) : node_(node), config_(std::move(config)) {}
  Status advertise();
  template <typename T>
  Status advertiseOne(const std::string& topic, QoS qos);

  Node& node_;
  CameraNodeConfig config_;
  std::unique_ptr<FrameSource> source_;
  std::map<std::string, RawPublisher> publishers_;  // by relative topic
  std::vector<RawPublisher> imagePublishers_;
  int64_t published_ = 0;
  int64_t next_ = 0;  // next stream index
};

// The whole program (main.cpp calls it): parameters, node, publisher; exit code.
int runCameraNodeMain(int argc, char** argv);

}  // namespace modelcap
