// A studio frame set as the feature-detector receives it: the calibrations and the segmenter's
// silhouettes of subject 1 in the capture pose, seen by the orthogonal4 rig at 640x480.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "image.pb.h"
#include "modelcap/camera_node/camera_node.hpp"
#include "modelcap/core/status.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"
#include "modelcap/studio/studio.hpp"
#include "silhouette.pb.h"

namespace modelcap::fdtest {

struct StudioSet {
  std::vector<std::string> views;                      // front, left, back, right
  std::vector<msgs::CameraCalibration> calibrations;   // per view
  std::vector<msgs::Silhouette> silhouettes;           // per view, seq 0, stamp 0
  std::vector<msgs::Image> images;                     // per view, seq 0, stamp 0 (raw bgr8)
  std::vector<cv::Mat> truthMasks;                     // per view
  std::vector<std::vector<ViewPoint>> truthLandmarks;  // per view, subject landmark order
  std::vector<std::string> landmarkNames;              // subject landmark order
};

// Rendered and segmented once per test binary.
inline const StudioSet& studioSet() {
  static const StudioSet set = [] {
    StudioSet s;
    StudioOptions o;
    o.subjectSeed = 1;
    auto studio = Studio::create(o);
    MC_CHECK(studio.isOk(), studio.status().message().c_str());
    StudioFrame frame;
    Status st = (*studio)->frame(0, &frame);
    MC_CHECK(st.isOk(), st.message().c_str());
    auto seg = SegmenterLogic::create(SegmenterNodeOptions{});
    MC_CHECK(seg.isOk(), seg.status().message().c_str());
    for (const auto& l : (*studio)->subject().landmarks) s.landmarkNames.push_back(l.name);
    const auto& cams = (*studio)->cameras();
    for (size_t i = 0; i < cams.size(); ++i) {
      s.views.push_back(cams[i].name);
      s.calibrations.push_back(toCalibrationMsg(cams[i]));
      msgs::Image img;
      st = toImageMsg(frame.views[i].render.colour, "raw", 90, &img);
      MC_CHECK(st.isOk(), st.message().c_str());
      img.mutable_header()->set_frame_id(cams[i].name);
      img.mutable_header()->set_seq(0);
      img.mutable_header()->set_stamp_ns(0);
      s.silhouettes.push_back(seg->process(cams[i].name, img).silhouette);
      s.images.push_back(img);
      s.truthMasks.push_back(frame.views[i].render.mask);
      s.truthLandmarks.push_back(frame.views[i].landmarks);
    }
    return s;
  }();
  return set;
}

// The silhouette of view `i` as frame set `seq` (stamp seq * 40 ms).
inline msgs::Silhouette silhouetteOf(size_t i, uint64_t seq) {
  msgs::Silhouette s = studioSet().silhouettes[i];
  s.mutable_header()->set_seq(seq);
  s.mutable_header()->set_stamp_ns(static_cast<int64_t>(seq) * 40'000'000);
  return s;
}

// The camera image of view `i` as frame set `seq` (the silhouette's header).
inline msgs::Image imageOf(size_t i, uint64_t seq) {
  msgs::Image m = studioSet().images[i];
  m.mutable_header()->set_seq(seq);
  m.mutable_header()->set_stamp_ns(static_cast<int64_t>(seq) * 40'000'000);
  return m;
}

}  // namespace modelcap::fdtest
