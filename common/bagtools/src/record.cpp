#include <google/protobuf/descriptor.h>

#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/type_support.hpp"

namespace modelcap::bagtools {

IncomingMessage incomingFrom(const RawMessage& m, int64_t receiveTimeNs) {
  IncomingMessage in;
  in.topic = m.info.topic;
  in.type = m.info.type;
  if (m.info.publisher) in.descriptorSet = m.info.publisher->descriptor_set();
  in.seq = m.info.seq;
  in.publishTimeNs = m.info.publishTimeNs;
  in.receiveTimeNs = receiveTimeNs;
  in.data = m.data;
  in.size = m.size;
  return in;
}

namespace pb = google::protobuf;

Status FlushingSink::write(const void* data, size_t size) {
  Status s = inner_->write(data, size);
  if (!s.isOk()) return s;
  return inner_->flush();
}

std::string splitPath(const std::string& base, int index) {
  std::string stem = base;
  std::string ext;
  auto slash = base.find_last_of('/');
  auto dot = base.find_last_of('.');
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) {
    stem = base.substr(0, dot);
    ext = base.substr(dot);
  }
  return str(stem, "_", index, ext.empty() ? std::string(".mcap") : ext);
}

std::optional<int64_t> headerStampNs(const pb::Message& message) {
  const pb::Descriptor* d = message.GetDescriptor();
  const pb::FieldDescriptor* header = d->FindFieldByName("header");
  if (!header || header->is_repeated() ||
      header->cpp_type() != pb::FieldDescriptor::CPPTYPE_MESSAGE)
    return std::nullopt;
  const pb::FieldDescriptor* stamp = header->message_type()->FindFieldByName("stamp_ns");
  if (!stamp || stamp->is_repeated() || stamp->cpp_type() != pb::FieldDescriptor::CPPTYPE_INT64)
    return std::nullopt;
  const pb::Reflection* r = message.GetReflection();
  const pb::Message& h = r->GetMessage(message, header);
  return h.GetReflection()->GetInt64(h, stamp);
}

Result<std::unique_ptr<BagRecorder>> BagRecorder::open(const RecordOptions& options) {
  std::unique_ptr<BagRecorder> rec(new BagRecorder());
  rec->options_ = options;
  bag::WriterOptions wo;
  wo.compression = options.compression;
  wo.chunkSize = options.chunkSize;
  wo.fsyncIntervalSec = options.fsyncIntervalSec;
  wo.splitBytes = options.splitBytes;
  wo.library = "modelcap bag record";
  Status valid = wo.validate();
  if (!valid.isOk()) return valid;
  auto paths = std::make_shared<std::vector<std::string>>();
  rec->pathsShared_ = paths;
  Result<std::unique_ptr<bag::McapWriter>> writer = failedPrecondition("not opened");
  if (options.splitBytes > 0) {
    const std::string base = options.path;
    wo.openSplit = [base, paths](int index) -> Result<std::unique_ptr<bag::ByteSink>> {
      std::string p = splitPath(base, index);
      auto sink = bag::FileSink::open(p);
      if (!sink) return sink.status();
      paths->push_back(p);
      return std::unique_ptr<bag::ByteSink>(std::make_unique<FlushingSink>(std::move(*sink)));
    };
    writer = bag::McapWriter::open(std::unique_ptr<bag::ByteSink>(), wo);
  } else {
    auto sink = bag::FileSink::open(options.path);
    if (!sink) return sink.status();
    paths->push_back(options.path);
    writer = bag::McapWriter::open(std::make_unique<FlushingSink>(std::move(*sink)), wo);
  }
  if (!writer) return writer.status();
  rec->writer_ = std::move(*writer);
  rec->paths_ = *paths;
  return rec;
}

BagRecorder::~BagRecorder() {
  if (!closed_) (void)close();
}

Status BagRecorder::write(const IncomingMessage& m) {
  if (closed_) return failedPrecondition("the recorder is closed");
  auto key = std::make_pair(m.topic, m.type);
  auto ch = channels_.find(key);
  if (ch == channels_.end()) {
    std::string set = m.descriptorSet;
    if (!set.empty()) (void)types_.addDescriptorSet(set);
    if (set.empty()) {
      // Compiled-in types can be described without the publisher's help.
      auto proto = types_.prototype(m.type);
      if (!proto) {
        return notFound(str("no descriptor set for type ", m.type, " on ", m.topic,
                            "; the publisher did not register one"));
      }
      set = typeInfo((*proto)->GetDescriptor()).descriptorSet;
    }
    auto id = writer_->addProtobufTopic(m.topic, m.type, set);
    if (!id) return id.status();
    ch = channels_.emplace(key, *id).first;
    auto& ts = topics_[m.topic];
    ts.type = ts.type.empty() ? m.type : ts.type + ", " + m.type;
  }
  TypeState& ts = typeStates_[m.type];
  if (!ts.known) {
    ts.known = true;
    auto proto = types_.prototype(m.type);
    if (proto) {
      std::unique_ptr<pb::Message> probe((*proto)->New());
      ts.hasStamp = headerStampNs(*probe).has_value();
    }
  }
  int64_t publishTime = m.publishTimeNs;
  if (ts.hasStamp) {
    auto msg = types_.decode(m.type, m.data, m.size);
    if (msg) {
      auto stamp = headerStampNs(**msg);
      if (stamp && *stamp != 0) publishTime = *stamp;
    }
  }
  auto u64 = [](int64_t v) { return v < 0 ? uint64_t{0} : static_cast<uint64_t>(v); };
  Status s = writer_->write(ch->second, static_cast<uint32_t>(m.seq), u64(m.receiveTimeNs),
                            u64(publishTime),
                            std::string_view(reinterpret_cast<const char*>(m.data), m.size));
  if (!s.isOk()) return s;
  auto& st = topics_[m.topic];
  ++st.messages;
  st.bytes += m.size;
  ++total_;
  dirty_ = true;
  paths_ = *pathsShared_;
  return Status::ok();
}

Status BagRecorder::flush() {
  if (closed_ || !dirty_) return Status::ok();
  dirty_ = false;
  Status s = writer_->flush();
  paths_ = *pathsShared_;
  return s;
}

Status BagRecorder::close() {
  if (closed_) return Status::ok();
  closed_ = true;
  Status s = writer_->close();
  paths_ = *pathsShared_;
  return s;
}

}  // namespace modelcap::bagtools
