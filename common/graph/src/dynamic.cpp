#include "modelcap/graph/dynamic.hpp"

#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>
#include <google/protobuf/util/json_util.h>

#include "modelcap/core/strings.hpp"

namespace modelcap {

namespace pb = google::protobuf;

DynamicTypes::DynamicTypes() : factory_(std::make_unique<pb::DynamicMessageFactory>()) {}
DynamicTypes::~DynamicTypes() {
  // Messages made by the factory refer to the pools: the factory goes first.
  factory_.reset();
  pools_.clear();
}

Status DynamicTypes::addDescriptorSet(const std::string& bytes) {
  const std::string key = std::to_string(fnv1a64(bytes));
  if (pools_.count(key)) return Status::ok();
  pb::FileDescriptorSet set;
  if (!set.ParseFromString(bytes)) return dataLoss("a descriptor set could not be parsed");
  auto pool = std::make_unique<pb::DescriptorPool>();
  for (const auto& file : set.file()) {
    if (!pool->BuildFile(file)) {
      return invalidArgument(str("descriptor file '", file.name(), "' does not build"));
    }
  }
  for (const auto& file : set.file()) {
    const pb::FileDescriptor* fd = pool->FindFileByName(file.name());
    if (!fd) continue;
    std::function<void(const pb::Descriptor*)> add = [&](const pb::Descriptor* d) {
      byName_.emplace(d->full_name(), d);
      for (int i = 0; i < d->nested_type_count(); ++i) add(d->nested_type(i));
    };
    for (int i = 0; i < fd->message_type_count(); ++i) add(fd->message_type(i));
  }
  pools_.emplace(key, std::move(pool));
  return Status::ok();
}

Result<const pb::Message*> DynamicTypes::prototype(const std::string& fullName) {
  if (const pb::Descriptor* d = pb::DescriptorPool::generated_pool()->FindMessageTypeByName(fullName)) {
    if (const pb::Message* m = pb::MessageFactory::generated_factory()->GetPrototype(d)) return m;
  }
  auto it = byName_.find(fullName);
  if (it == byName_.end()) {
    return notFound(str("unknown message type '", fullName,
                        "': it is neither built into modelcap nor registered by a publisher "
                        "(check the spelling, e.g. modelcap.msgs.Header)"));
  }
  return factory_->GetPrototype(it->second);
}

Result<std::unique_ptr<pb::Message>> DynamicTypes::decode(const std::string& fullName,
                                                         const void* data, size_t size) {
  auto proto = prototype(fullName);
  if (!proto) return proto.status();
  std::unique_ptr<pb::Message> m((*proto)->New());
  if (!m->ParseFromArray(data, static_cast<int>(size))) {
    return dataLoss(str("a message of type ", fullName, " (", size, " bytes) does not parse"));
  }
  return m;
}

std::string toJson(const pb::Message& message) {
  std::string out;
  pb::util::JsonPrintOptions opts;
  opts.preserve_proto_field_names = true;
  opts.always_print_primitive_fields = true;
  auto st = pb::util::MessageToJsonString(message, &out, opts);
  if (!st.ok()) return str("{\"error\":\"", st.ToString(), "\"}");
  return out;
}

std::string toText(const pb::Message& message) {
  std::string out;
  pb::TextFormat::PrintToString(message, &out);
  return out;
}

namespace {
class Collector : public pb::io::ErrorCollector {
 public:
  std::string errors;
  void AddError(int line, pb::io::ColumnNumber column, const std::string& message) override {
    errors += str(errors.empty() ? "" : "; ", "line ", line + 1, " column ", column + 1, ": ",
                  message);
  }
};
}  // namespace

Status fromText(const std::string& text, pb::Message* message) {
  pb::TextFormat::Parser parser;
  Collector collector;
  parser.RecordErrorsTo(&collector);
  if (!parser.ParseFromString(text, message)) {
    return invalidArgument(str("bad ", message->GetDescriptor()->full_name(), " text: ",
                               collector.errors.empty() ? "parse error" : collector.errors));
  }
  return Status::ok();
}

}  // namespace modelcap
