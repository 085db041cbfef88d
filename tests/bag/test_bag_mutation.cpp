// Mutation test: >= 100 000 corrupted variants (byte flips, truncations, length-field edits)
// of small files; every variant must give a clean Status or a valid read. Built twice: plain
// (test_bag_mutation) and with -fsanitize=address,undefined (test_bag_asan).
#include <gtest/gtest.h>

#include <chrono>
#include <random>

#include "bag_test_util.hpp"
#include "check_bytes.hpp"

using namespace modelcap::bag;
using namespace modelcap::bag::testing;

namespace {

#ifndef MODELCAP_MUTATIONS
#define MODELCAP_MUTATIONS 35000
#endif

// Offsets of every record prefix (top level), so length fields can be edited.
std::vector<size_t> recordOffsets(const std::string& bytes) {
  std::vector<size_t> offs;
  MemorySource src(bytes);
  StreamReader r(src, StreamOptions{.checkCrcs = true, .expandChunks = false});
  StreamRecord rec;
  while (r.next(rec).value()) offs.push_back(rec.offset);
  return offs;
}

void mutateMany(const std::string& original, int variants, uint32_t seed, int* cleanReads) {
  std::mt19937_64 rng(seed);
  const auto offsets = recordOffsets(original);
  ASSERT_FALSE(offsets.empty());
  std::string v;
  for (int i = 0; i < variants; ++i) {
    v = original;
    switch (rng() % 6) {
      case 0:
      case 1: {  // flip 1-4 bytes
        int n = 1 + static_cast<int>(rng() % 4);
        for (int k = 0; k < n; ++k) v[rng() % v.size()] ^= static_cast<char>(1 + rng() % 255);
        break;
      }
      case 2:  // truncate
        v.resize(rng() % v.size());
        break;
      case 3: {  // edit a record length field
        size_t at = offsets[rng() % offsets.size()] + 1;
        uint64_t len = getU64(v.data() + at);
        const uint64_t choices[] = {0, len - 1, len + 1, len * 2, UINT64_MAX, 1ull << 40,
                                    v.size(), rng()};
        uint64_t nl = choices[rng() % 8];
        for (int b = 0; b < 8; ++b) v[at + b] = static_cast<char>(nl >> (8 * b));
        break;
      }
      case 4: {  // edit a 4-byte inner length (string/map/array) somewhere inside a record
        size_t at = offsets[rng() % offsets.size()] + 9 + rng() % 40;
        if (at + 4 <= v.size()) {
          uint32_t nl = static_cast<uint32_t>(rng() % 3 == 0 ? rng() : rng() % 64);
          for (int b = 0; b < 4; ++b) v[at + b] = static_cast<char>(nl >> (8 * b));
        }
        break;
      }
      default: {  // change an opcode
        v[offsets[rng() % offsets.size()]] = static_cast<char>(rng() % 20);
        break;
      }
    }
    int r = exerciseReaders(v);
    ASSERT_GE(r, 0) << "variant " << i << " (seed " << seed << ") broke an invariant: " << r;
    if (r & 1) ++*cleanReads;
  }
}

}  // namespace

TEST(BagMutation, HundredThousandVariantsNeverCrash) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string files[] = {makeBag(Compression::kNone, 300, 25),
                               makeBag(Compression::kLz4, 300, 25),
                               makeBag(Compression::kZstd, 300, 25)};
  int clean = 0;
  uint32_t seed = 1;
  for (const auto& f : files) {
    ASSERT_FALSE(f.empty());
    ASSERT_EQ(exerciseReaders(f), 7);
    mutateMany(f, MODELCAP_MUTATIONS, seed++, &clean);
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("mutation: %d variants, %d still read cleanly, %.2f s\n", 3 * MODELCAP_MUTATIONS,
              clean, s);
}
