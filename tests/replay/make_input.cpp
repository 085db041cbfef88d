// Writes the replay test's input bag: /in and /b, 100 frames at 25 Hz, both topics with the
// same stamps (so equal log times must replay in recorded order). Deterministic bytes.
#include <cstdio>

#include "header.pb.h"
#include "modelcap/bag/writer.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/type_support.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT.mcap\n", argv[0]);
    return 2;
  }
  modelcap::bag::WriterOptions wo;
  wo.compression = modelcap::bag::Compression::kNone;
  auto w = modelcap::bag::McapWriter::open(argv[1], wo);
  if (!w) {
    std::fprintf(stderr, "%s\n", w.status().toString().c_str());
    return 1;
  }
  const auto& type = modelcap::typeInfoOf<modelcap::msgs::Header>();
  auto in = (*w)->addProtobufTopic("/in", type.name, type.descriptorSet);
  auto b = (*w)->addProtobufTopic("/b", type.name, type.descriptorSet);
  if (!in || !b) return 1;
  for (uint32_t i = 0; i < 100; ++i) {
    const uint64_t t = 1000000000ull + i * 40000000ull;
    for (int k = 0; k < 2; ++k) {
      modelcap::msgs::Header h;
      h.set_stamp_ns(static_cast<int64_t>(t));
      h.set_seq(i + 1);
      h.set_frame_id(modelcap::str(k == 0 ? "in" : "b", " frame ", i));
      if (!(*w)->write(k == 0 ? *in : *b, i + 1, t, t, h.SerializeAsString()).isOk()) return 1;
    }
  }
  return (*w)->close().isOk() ? 0 : 1;
}
