// What travels with every message so a receiver can check its type: the full Protobuf
// type name, a schema hash, and the FileDescriptorSet that generic tools decode with.
#pragma once

#include <google/protobuf/descriptor.h>

#include <cstdint>
#include <string>

namespace modelcap {

struct TypeInfo {
  std::string name;           // full type name, e.g. "modelcap.msgs.Header"
  uint64_t schemaHash = 0;    // FNV-1a 64 over the message's schema and every type it uses
  std::string descriptorSet;  // serialized google.protobuf.FileDescriptorSet, deps first
};

// Computed once per type and cached; safe from any thread.
const TypeInfo& typeInfo(const google::protobuf::Descriptor* descriptor);

template <typename T>
const TypeInfo& typeInfoOf() {
  return typeInfo(T::descriptor());
}

// The transitive FileDescriptorSet of a file, dependencies before dependants.
std::string buildDescriptorSet(const google::protobuf::FileDescriptor* file);

}  // namespace modelcap
