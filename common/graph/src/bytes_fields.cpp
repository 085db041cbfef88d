#include "modelcap/graph/bytes_fields.hpp"

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/wire_format_lite.h>

#include <algorithm>
#include <climits>
#include <cstring>

#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

namespace pb = google::protobuf;
using pb::internal::WireFormatLite;

// Merges whole fields data[0, size) into `message`.
bool mergeSegment(const uint8_t* data, size_t size, pb::Message& message) {
  if (size == 0) return true;
  pb::io::CodedInputStream in(data, static_cast<int>(size));
  return message.MergePartialFromCodedStream(&in) && in.ConsumedEntireMessage() &&
         in.CurrentPosition() == static_cast<int>(size);
}

}  // namespace

Status checkBytesFields(const pb::Descriptor* type, const std::vector<int>& numbers) {
  for (size_t i = 0; i < numbers.size(); ++i) {
    const pb::FieldDescriptor* f = type->FindFieldByNumber(numbers[i]);
    if (f == nullptr) {
      return invalidArgument(str(type->full_name(), " has no field number ", numbers[i],
                                 " (use the generated k...FieldNumber constant)"));
    }
    if (f->real_containing_oneof() != nullptr) {
      return invalidArgument(str("field ", f->name(), " (", numbers[i], ") of ", type->full_name(),
                                 " is in the oneof ", f->real_containing_oneof()->name(),
                                 "; a field held outside the message cannot be in a oneof"));
    }
    if (f->type() != pb::FieldDescriptor::TYPE_BYTES || f->is_repeated()) {
      return invalidArgument(str("field ", f->name(), " (", numbers[i], ") of ", type->full_name(),
                                 " is a ", f->is_repeated() ? "repeated " : "", f->type_name(),
                                 " field; only a singular bytes field can be held outside the "
                                 "message"));
    }
    if (std::find(numbers.begin(), numbers.begin() + static_cast<std::ptrdiff_t>(i), numbers[i]) !=
        numbers.begin() + static_cast<std::ptrdiff_t>(i)) {
      return invalidArgument(
          str("field ", f->name(), " of ", type->full_name(), " is given twice"));
    }
  }
  return Status::ok();
}

Status checkFieldsBeside(const pb::Message& message, std::initializer_list<BytesField> fields) {
  const pb::Descriptor* type = message.GetDescriptor();
  std::vector<int> numbers;
  for (const auto& f : fields) numbers.push_back(f.number);
  MC_RETURN_IF_ERROR(checkBytesFields(type, numbers));
  for (const auto& f : fields) {
    const pb::FieldDescriptor* field = type->FindFieldByNumber(f.number);
    if (message.GetReflection()->HasField(message, field)) {
      return invalidArgument(str("field ", field->name(),
                                 " is given beside the message and set in it too; clear it in "
                                 "the message"));
    }
  }
  return Status::ok();
}

bool parseBorrowing(const uint8_t* data, size_t size, const std::vector<int>& numbers,
                    pb::Message& message, std::vector<BytesField>& borrowed) {
  message.Clear();
  borrowed.resize(numbers.size());
  for (size_t i = 0; i < numbers.size(); ++i) borrowed[i] = {numbers[i], {}};
  if (size > static_cast<size_t>(INT_MAX)) return false;
  pb::io::CodedInputStream in(data, static_cast<int>(size));
  size_t segmentStart = 0;  // first byte of the fields not yet merged
  while (true) {
    const size_t fieldStart = static_cast<size_t>(in.CurrentPosition());
    const uint32_t tag = in.ReadTag();
    if (tag == 0) {
      if (fieldStart != size) return false;  // a zero tag inside the data
      break;
    }
    const int number = static_cast<int>(WireFormatLite::GetTagFieldNumber(tag));
    auto want = std::find(numbers.begin(), numbers.end(), number);
    if (want == numbers.end() ||
        WireFormatLite::GetTagWireType(tag) != WireFormatLite::WIRETYPE_LENGTH_DELIMITED) {
      if (!WireFormatLite::SkipField(&in, tag)) return false;
      continue;
    }
    int length = 0;  // a size: a varint beyond INT_MAX is refused, as a parse refuses it
    if (!in.ReadVarintSizeAsInt(&length)) return false;
    const size_t start = static_cast<size_t>(in.CurrentPosition());
    if (static_cast<size_t>(length) > size - start || !in.Skip(length)) return false;
    if (!mergeSegment(data + segmentStart, fieldStart - segmentStart, message)) return false;
    segmentStart = start + length;
    borrowed[static_cast<size_t>(want - numbers.begin())].bytes = {
        reinterpret_cast<const char*>(data + start), static_cast<size_t>(length)};
  }
  return mergeSegment(data + segmentStart, size - segmentStart, message) && message.IsInitialized();
}

size_t serializedSizeWith(const pb::Message& message, std::initializer_list<BytesField> fields) {
  size_t n = message.ByteSizeLong();
  for (const auto& f : fields) {
    n += WireFormatLite::TagSize(f.number, WireFormatLite::TYPE_BYTES) +
         pb::io::CodedOutputStream::VarintSize64(f.bytes.size()) + f.bytes.size();
  }
  return n;
}

uint8_t* serializeWith(const pb::Message& message, std::initializer_list<BytesField> fields,
                       uint8_t* out) {
  out = message.SerializeWithCachedSizesToArray(out);
  for (const auto& f : fields) {
    out = WireFormatLite::WriteTagToArray(f.number, WireFormatLite::WIRETYPE_LENGTH_DELIMITED, out);
    out = pb::io::CodedOutputStream::WriteVarint64ToArray(f.bytes.size(), out);
    if (!f.bytes.empty()) std::memcpy(out, f.bytes.data(), f.bytes.size());
    out += f.bytes.size();
  }
  return out;
}

}  // namespace modelcap
