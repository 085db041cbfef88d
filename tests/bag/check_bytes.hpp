// Runs every reader over arbitrary bytes; used by the mutation test and the fuzzer.
// Whatever the input, each call must return (a Status or data), never crash or hang.
#pragma once

#include <string>
#include <string_view>

#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/recover.hpp"

namespace modelcap::bag::testing {

// Returns a bit mask: 1 = stream read clean, 2 = indexed read clean, 4 = recover succeeded.
inline int exerciseReaders(std::string_view bytes) {
  int result = 0;
  {
    MemorySource src(bytes);
    StreamReader r(src);
    StreamRecord rec;
    bool ok = true;
    for (int guard = 0; guard < 1000000; ++guard) {
      auto got = r.next(rec);
      if (!got) {
        if (got.status().message().empty()) return -1;
        if (!r.canContinue()) {
          ok = false;
          break;
        }
        continue;
      }
      if (!*got) break;
    }
    if (ok) result |= 1;
  }
  {
    auto reader = McapReader::open(std::make_unique<MemorySource>(bytes));
    if (reader) {
      (void)reader.value()->info();
      Status s = reader.value()->forEach({}, [](const MessageView&) { return true; });
      ReadFilter f;
      f.topics = {"/pose"};
      f.startNs = 1200;
      Status s2 = reader.value()->forEach(f, [](const MessageView&) { return true; });
      for (const auto& a : reader.value()->attachmentIndexes()) (void)reader.value()->readAttachment(a);
      if (s.isOk() && s2.isOk()) result |= 2;
    }
  }
  {
    MemorySource src(bytes);
    std::string out;
    auto rr = recover(src, std::make_unique<MemorySink>(&out));
    if (rr) {
      result |= 4;
      // What recover writes must always read back.
      auto back = McapReader::open(std::make_unique<MemorySource>(out));
      if (!back) return -2;
      if (!back.value()->forEach({}, [](const MessageView&) { return true; }).isOk()) return -3;
    }
  }
  return result;
}

}  // namespace modelcap::bag::testing
