// Large `bytes` fields kept out of a message's std::string: a publisher sends an image from
// its own buffer, a subscriber reads it where it arrived. Protobuf (3.21) parses a bytes
// field by copying it into a std::string and serializes it by copying it out again; for a
// megabyte payload those copies cost about as much as the transport itself.
#pragma once

#include <google/protobuf/message.h>

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string_view>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap {

// A top-level `bytes` field of a message held outside the message.
struct BytesField {
  int number = 0;          // the field's number, e.g. msgs::Image::kDataFieldNumber
  std::string_view bytes;  // its contents
};

// Top-level singular `bytes` fields that a typed subscriber reads in place: they are not
// parsed into the message (which has them empty) but handed over in MessageInfo::borrowed,
// pointing into the received frame. A consumer that only reads a large payload (decodes an
// image, checksums a blob) saves the copy a parse makes of it.
struct BorrowBytes {
  std::vector<int> fields;
};

// OK when every number is a singular `bytes` field of `type`, none twice; otherwise an
// InvalidArgument that names the field and what it is.
Status checkBytesFields(const google::protobuf::Descriptor* type, const std::vector<int>& numbers);

// OK when `fields` can be written beside `message` (serializeWith): checkBytesFields on
// their numbers, and none of them set in the message itself.
Status checkFieldsBeside(const google::protobuf::Message& message,
                         std::initializer_list<BytesField> fields);

// Parses `data` into `message` (cleared first) except the top-level fields `numbers`, whose
// contents go to `borrowed` (one entry per number, in that order) as views into `data`. A
// field that occurs more than once keeps its last occurrence, as a parse does; one that does
// not occur is empty. False when `data` is not a valid serialization.
bool parseBorrowing(const uint8_t* data, size_t size, const std::vector<int>& numbers,
                    google::protobuf::Message& message, std::vector<BytesField>& borrowed);

// The serialized size of `message` followed by `fields`; computes the message's cached
// sizes, which serializeWith() then uses.
size_t serializedSizeWith(const google::protobuf::Message& message,
                          std::initializer_list<BytesField> fields);
// Writes `message` and then `fields` (tag, length, bytes) to `out`, which has room for
// serializedSizeWith(); returns the end. A parser reads the result as `message` with the
// fields set: field order does not matter on the wire.
uint8_t* serializeWith(const google::protobuf::Message& message,
                       std::initializer_list<BytesField> fields, uint8_t* out);

}  // namespace modelcap
