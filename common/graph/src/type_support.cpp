#include "modelcap/graph/type_support.hpp"

#include <google/protobuf/descriptor.pb.h>

#include <map>
#include <mutex>
#include <set>

#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

namespace pb = google::protobuf;

void addFile(const pb::FileDescriptor* file, std::set<std::string>& seen,
             pb::FileDescriptorSet& set) {
  if (!seen.insert(file->name()).second) return;
  for (int i = 0; i < file->dependency_count(); ++i) addFile(file->dependency(i), seen, set);
  file->CopyTo(set.add_file());
}

// Hashes the message, then every message and enum type its fields use, in a fixed order.
void hashMessage(const pb::Descriptor* d, std::set<std::string>& seen, uint64_t& h) {
  if (!seen.insert(d->full_name()).second) return;
  pb::DescriptorProto proto;
  d->CopyTo(&proto);
  std::string bytes;
  proto.SerializeToString(&bytes);
  h = fnv1a64(d->full_name(), h);
  h = fnv1a64(bytes, h);
  for (int i = 0; i < d->field_count(); ++i) {
    const pb::FieldDescriptor* f = d->field(i);
    if (f->message_type()) hashMessage(f->message_type(), seen, h);
    if (f->enum_type() && seen.insert(f->enum_type()->full_name()).second) {
      pb::EnumDescriptorProto e;
      f->enum_type()->CopyTo(&e);
      std::string eb;
      e.SerializeToString(&eb);
      h = fnv1a64(f->enum_type()->full_name(), h);
      h = fnv1a64(eb, h);
    }
  }
}

}  // namespace

std::string buildDescriptorSet(const pb::FileDescriptor* file) {
  pb::FileDescriptorSet set;
  std::set<std::string> seen;
  addFile(file, seen, set);
  std::string out;
  set.SerializeToString(&out);
  return out;
}

const TypeInfo& typeInfo(const pb::Descriptor* descriptor) {
  static std::mutex mutex;
  static std::map<const pb::Descriptor*, TypeInfo> cache;
  std::lock_guard<std::mutex> lock(mutex);
  auto it = cache.find(descriptor);
  if (it != cache.end()) return it->second;
  TypeInfo info;
  info.name = descriptor->full_name();
  std::set<std::string> seen;
  uint64_t h = 0xcbf29ce484222325ULL;
  hashMessage(descriptor, seen, h);
  info.schemaHash = h;
  info.descriptorSet = buildDescriptorSet(descriptor->file());
  return cache.emplace(descriptor, std::move(info)).first->second;
}

}  // namespace modelcap
