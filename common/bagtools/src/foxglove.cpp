#include <Eigen/Geometry>

#include <cmath>

#include "foxglove/CameraCalibration.pb.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawImage.pb.h"
#include "image.pb.h"
#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/type_support.hpp"
#include "silhouette.pb.h"

namespace modelcap::bagtools {
namespace {

void setStamp(google::protobuf::Timestamp* t, int64_t ns) {
  t->set_seconds(ns / 1000000000);
  t->set_nanos(static_cast<int32_t>(ns % 1000000000));
}

// The data's time: the header stamp, or the log time when the producer left it 0.
int64_t stampOf(const msgs::Header& h, const IncomingMessage& m) {
  return h.stamp_ns() != 0 ? h.stamp_ns() : m.receiveTimeNs;
}

// The camera frame: the header's frame_id (the view), else the topic's second segment.
std::string frameOf(const msgs::Header& h, const std::string& topic) {
  if (!h.frame_id().empty()) return h.frame_id();
  auto parts = split(topic, '/');
  return parts.size() > 2 ? parts[2] : topic;
}

template <typename T>
FoxgloveMessage make(const std::string& topic, const T& message) {
  return {topic, &typeInfoOf<T>(), message.SerializeAsString()};
}

// An image file's bytes (`format` png or jpeg) as the view's CompressedImage beside `m`.
FoxgloveMessage compressedImage(const IncomingMessage& m, const msgs::Header& header,
                                const std::string& data, const std::string& format) {
  foxglove::CompressedImage c;
  setStamp(c.mutable_timestamp(), stampOf(header, m));
  c.set_frame_id(frameOf(header, m.topic));
  c.set_data(data);
  c.set_format(format);
  return make(kFoxglovePrefix + m.topic, c);
}

void fromImage(const IncomingMessage& m, std::vector<FoxgloveMessage>& out) {
  msgs::Image in;
  if (!in.ParseFromArray(m.data, static_cast<int>(m.size)) || in.data().empty()) return;
  const std::string topic = kFoxglovePrefix + m.topic;
  const std::string& e = in.encoding();
  if (e == "png" || e == "jpeg" || e == "jpg") {
    out.push_back(compressedImage(m, in.header(), in.data(), e == "jpg" ? "jpeg" : e));
    return;
  }
  foxglove::RawImage r;
  setStamp(r.mutable_timestamp(), stampOf(in.header(), m));
  r.set_frame_id(frameOf(in.header(), m.topic));
  r.set_width(in.width());
  r.set_height(in.height());
  r.set_encoding(e);  // bgr8, rgb8, mono8, mono16, 32FC1: names Foxglove uses too
  r.set_step(in.step());
  r.set_data(in.data());
  out.push_back(make(topic, r));
}

void fromSilhouette(const IncomingMessage& m, std::vector<FoxgloveMessage>& out) {
  msgs::Silhouette in;
  if (!in.ParseFromArray(m.data, static_cast<int>(m.size)) || in.mask_png().empty()) return;
  out.push_back(compressedImage(m, in.header(), in.mask_png(), "png"));
}

void fromCalibration(const IncomingMessage& m, std::vector<FoxgloveMessage>& out) {
  msgs::CameraCalibration in;
  if (!in.ParseFromArray(m.data, static_cast<int>(m.size)) || in.k_size() != 9) return;
  const std::string frame = frameOf(in.header(), m.topic);
  const int64_t stamp = stampOf(in.header(), m);
  foxglove::CameraCalibration c;
  setStamp(c.mutable_timestamp(), stamp);
  c.set_frame_id(frame);
  c.set_width(in.width());
  c.set_height(in.height());
  // OpenCV's k1 k2 p1 p2 [k3] is ROS's plumb_bob; with k4..k6, rational_polynomial.
  c.set_distortion_model(in.dist_size() > 5 ? "rational_polynomial" : "plumb_bob");
  for (double d : in.dist()) c.add_d(d);
  for (int i = in.dist_size(); i < 5; ++i) c.add_d(0.0);
  for (double k : in.k()) c.add_k(k);
  for (int i = 0; i < 9; ++i) c.add_r(i % 4 == 0 ? 1.0 : 0.0);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) c.add_p(in.k(r * 3 + col));
    c.add_p(0.0);
  }
  out.push_back(make(kFoxglovePrefix + m.topic, c));
  if (in.r_size() != 9 || in.t_size() != 3) return;
  // x_cam = R x_world + t: the camera in modelcap's world is (R^T, -R^T t).
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = in.r(i);
  const Eigen::Vector3d t(in.t(0), in.t(1), in.t(2));
  const Eigen::Quaterniond q(R.transpose());
  const Eigen::Vector3d centre = -R.transpose() * t;
  foxglove::FrameTransforms tf;
  // modelcap's world has +Y up; Foxglove's 3D panel lays its grid in the XY plane of the
  // display frame. "studio" is modelcap's world, turned +90 degrees about x under a +Z-up
  // "world", so the floor is the grid.
  auto* up = tf.add_transforms();
  setStamp(up->mutable_timestamp(), stamp);
  up->set_parent_frame_id("world");
  up->set_child_frame_id(kFoxgloveStudioFrame);
  up->mutable_translation();
  up->mutable_rotation()->set_x(std::sqrt(0.5));
  up->mutable_rotation()->set_w(std::sqrt(0.5));
  auto* f = tf.add_transforms();
  setStamp(f->mutable_timestamp(), stamp);
  f->set_parent_frame_id(kFoxgloveStudioFrame);
  f->set_child_frame_id(frame);
  f->mutable_translation()->set_x(centre.x());
  f->mutable_translation()->set_y(centre.y());
  f->mutable_translation()->set_z(centre.z());
  f->mutable_rotation()->set_x(q.x());
  f->mutable_rotation()->set_y(q.y());
  f->mutable_rotation()->set_z(q.z());
  f->mutable_rotation()->set_w(q.w());
  out.push_back(make(kFoxgloveTfTopic, tf));
}

}  // namespace

std::vector<FoxgloveMessage> toFoxglove(const IncomingMessage& message) {
  std::vector<FoxgloveMessage> out;
  if (message.type == msgs::Image::descriptor()->full_name()) {
    fromImage(message, out);
  } else if (message.type == msgs::Silhouette::descriptor()->full_name()) {
    fromSilhouette(message, out);
  } else if (message.type == msgs::CameraCalibration::descriptor()->full_name()) {
    fromCalibration(message, out);
  }
  return out;
}

Status writeWithFoxglove(BagRecorder& recorder, const IncomingMessage& message, bool foxglove) {
  MC_RETURN_IF_ERROR(recorder.write(message));
  if (!foxglove) return Status::ok();
  for (const auto& f : toFoxglove(message)) {
    IncomingMessage c;
    c.topic = f.topic;
    c.type = f.type->name;
    c.descriptorSet = f.type->descriptorSet;
    c.seq = message.seq;
    c.publishTimeNs = message.publishTimeNs;
    c.receiveTimeNs = message.receiveTimeNs;
    c.data = reinterpret_cast<const uint8_t*>(f.bytes.data());
    c.size = f.bytes.size();
    MC_RETURN_IF_ERROR(recorder.write(c));
  }
  return Status::ok();
}

}  // namespace modelcap::bagtools
