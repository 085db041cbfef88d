// Shared helpers for the bag tests: deterministic sample files in memory.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/writer.hpp"

namespace modelcap::bag::testing {

struct Sample {
  uint16_t channel;
  uint32_t sequence;
  uint64_t logTime;
  std::string data;
};

// Writes `count` messages on three topics with pseudo-random times and sizes.
inline std::string makeBag(Compression compression, uint64_t chunkSize, int count,
                           std::vector<Sample>* written = nullptr, uint32_t seed = 7) {
  std::string bytes;
  auto sink = std::make_unique<MemorySink>(&bytes);
  WriterOptions o;
  o.compression = compression;
  o.chunkSize = chunkSize;
  auto w = McapWriter::open(std::move(sink), o);
  if (!w) return {};
  auto& wr = *w.value();
  uint16_t s1 = wr.addSchema("modelcap.msgs.Image", "protobuf", std::string("\x0a\x03" "abc", 5)).value();
  uint16_t s2 = wr.addSchema("modelcap.msgs.Pose", "protobuf", "pose-descriptor").value();
  uint16_t c[3] = {wr.addChannel("/camera/front/image", s1, "protobuf", {{"k", "v"}}).value(),
                   wr.addChannel("/pose", s2, "protobuf").value(),
                   wr.addChannel("/log", 0, "json").value()};
  std::mt19937 rng(seed);
  for (int i = 0; i < count; ++i) {
    Sample s;
    s.channel = c[rng() % 3];
    s.sequence = static_cast<uint32_t>(i);
    s.logTime = 1000 + rng() % 500;
    s.data.resize(rng() % 300);
    for (auto& ch : s.data) ch = static_cast<char>(rng() % 7);  // compressible
    if (!wr.write(s.channel, s.sequence, s.logTime, s.logTime + 1, s.data).isOk()) return {};
    if (written) written->push_back(std::move(s));
  }
  if (!wr.close().isOk()) return {};
  return bytes;
}

// Reads every record with the stream reader; returns the status that stopped it.
inline Status streamAll(std::string_view bytes, size_t* messages = nullptr,
                        size_t* records = nullptr) {
  MemorySource src(bytes);
  StreamReader r(src);
  StreamRecord rec;
  size_t m = 0;
  size_t n = 0;
  for (;;) {
    auto got = r.next(rec);
    if (!got) {
      if (messages) *messages = m;
      if (records) *records = n;
      return got.status();
    }
    if (!*got) break;
    ++n;
    if (std::holds_alternative<Message>(rec.record)) ++m;
  }
  if (messages) *messages = m;
  if (records) *records = n;
  return Status::ok();
}

// Opens with the indexed reader and reads every message; returns the first failure.
inline Status indexedAll(std::string_view bytes, size_t* messages = nullptr) {
  auto r = McapReader::open(std::make_unique<MemorySource>(bytes));
  if (!r) return r.status();
  size_t m = 0;
  Status s = r.value()->forEach({}, [&](const MessageView&) {
    ++m;
    return true;
  });
  if (messages) *messages = m;
  return s;
}

}  // namespace modelcap::bag::testing
