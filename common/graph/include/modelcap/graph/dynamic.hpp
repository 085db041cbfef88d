// Messages of types known only at run time, from the FileDescriptorSets publishers
// register: generic tools (topic echo/pub, the recorder) decode and build any type.
#pragma once

#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>

#include <map>
#include <memory>
#include <string>

#include "modelcap/core/status.hpp"

namespace modelcap {

class DynamicTypes {
 public:
  DynamicTypes();
  ~DynamicTypes();

  // Adds every file of a serialized FileDescriptorSet (idempotent).
  Status addDescriptorSet(const std::string& serializedSet);
  // A prototype for `fullName`: compiled-in types first, then added descriptor sets.
  Result<const google::protobuf::Message*> prototype(const std::string& fullName);
  // A new message of the type, parsed from `bytes`.
  Result<std::unique_ptr<google::protobuf::Message>> decode(const std::string& fullName,
                                                           const void* data, size_t size);

 private:
  std::map<std::string, std::unique_ptr<google::protobuf::DescriptorPool>> pools_;  // by set hash
  std::unique_ptr<google::protobuf::DynamicMessageFactory> factory_;
  std::map<std::string, const google::protobuf::Descriptor*> byName_;
};

// One-line JSON of a message (proto3 JSON mapping, field names as in the .proto).
std::string toJson(const google::protobuf::Message& message);
// Protobuf text format, multi-line.
std::string toText(const google::protobuf::Message& message);
// Parses Protobuf text format into `message`, with the parser's error and where it is.
Status fromText(const std::string& text, google::protobuf::Message* message);

}  // namespace modelcap
