// FrameSetSync: frame sets from several streams, complete or pushed out incomplete, late and
// duplicate messages counted, order independent of arrival within a set.
#include <gtest/gtest.h>

#include <string>

#include "modelcap/graph/frame_sync.hpp"

namespace modelcap {
namespace {

using Sync = FrameSetSync<std::string>;

TEST(FrameSetSync, ASetIsHandedOutWhenEveryRequiredSlotHasArrived) {
  Sync sync({true, true, false}, 4);
  EXPECT_TRUE(sync.add(1, {7, 70}, "b").empty());
  auto out = sync.add(0, {7, 70}, "a");
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete);
  EXPECT_EQ(out[0].key.seq, 7u);
  EXPECT_EQ(*out[0].items[0], "a");
  EXPECT_EQ(*out[0].items[1], "b");
  EXPECT_FALSE(out[0].items[2]) << "an optional slot that has not come";
  EXPECT_EQ(sync.pending(), 0u);
  EXPECT_EQ(sync.counters().complete, 1u);
}

TEST(FrameSetSync, AStampAndASeqBothNameTheSet) {
  Sync sync({true, true}, 4);
  EXPECT_TRUE(sync.add(0, {1, 100}, "a").empty());
  EXPECT_TRUE(sync.add(1, {1, 200}, "b").empty()) << "same seq, other stamp: another set";
  EXPECT_EQ(sync.pending(), 2u);
}

TEST(FrameSetSync, AWaitingSetIsPushedOutByNewerOnesNamingWhatItMissed) {
  Sync sync({true, true}, 2);
  EXPECT_TRUE(sync.add(0, {1, 1}, "a1").empty());
  EXPECT_TRUE(sync.add(0, {2, 2}, "a2").empty());
  auto out = sync.add(0, {3, 3}, "a3");  // a third set: the first has waited for two newer ones
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FALSE(out[0].complete);
  EXPECT_EQ(out[0].key.seq, 1u);
  ASSERT_EQ(out[0].missing.size(), 1u);
  EXPECT_EQ(out[0].missing[0], 1u);
  // The second set completes normally afterwards.
  out = sync.add(1, {2, 2}, "b2");
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete);
  EXPECT_EQ(out[0].key.seq, 2u);
  EXPECT_EQ(sync.counters().incomplete, 1u);
}

TEST(FrameSetSync, LateAndSecondMessagesAreCountedAndDropped) {
  Sync sync({true, true}, 2);
  (void)sync.add(0, {1, 1}, "a");
  (void)sync.add(1, {1, 1}, "b");  // complete, handed out
  EXPECT_TRUE(sync.add(0, {1, 1}, "late").empty());
  EXPECT_EQ(sync.counters().late, 1u);
  (void)sync.add(0, {2, 2}, "a");
  EXPECT_TRUE(sync.add(0, {2, 2}, "again").empty());
  EXPECT_EQ(sync.counters().duplicates, 1u);
  auto out = sync.add(1, {2, 2}, "b");
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(*out[0].items[0], "a") << "the first message of a slot is kept";
}

TEST(FrameSetSync, AnOldKeyIsLateAndPushesNoNewerSetOut) {
  Sync sync({true, true}, 2);
  (void)sync.add(0, {10, 10}, "a");
  (void)sync.add(1, {10, 10}, "b");  // set 10 complete and handed out
  (void)sync.add(0, {11, 11}, "a");
  (void)sync.add(0, {12, 12}, "a");  // 11 and 12 wait
  EXPECT_TRUE(sync.add(0, {3, 3}, "stale").empty()) << "a message of long ago starts no set";
  EXPECT_EQ(sync.counters().late, 1u);
  EXPECT_EQ(sync.pending(), 2u);
  auto out = sync.add(1, {11, 11}, "b");
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].complete);
}

TEST(FrameSetSync, FlushHandsOutWhatIsLeftOldestFirst) {
  Sync sync({true, true}, 4);
  (void)sync.add(0, {5, 5}, "x");
  (void)sync.add(1, {6, 6}, "y");
  auto out = sync.flush();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].key.seq, 5u);
  EXPECT_EQ(out[1].key.seq, 6u);
  EXPECT_FALSE(out[0].complete);
  EXPECT_EQ(sync.pending(), 0u);
}

TEST(FrameSetSync, TheSameMessagesInAnotherOrderWithinASetGiveTheSameSets) {
  std::vector<std::vector<std::string>> results;
  for (int order = 0; order < 2; ++order) {
    Sync sync({true, true, true}, 3);
    std::vector<std::string> got;
    for (uint64_t seq = 0; seq < 5; ++seq) {
      for (size_t k = 0; k < 3; ++k) {
        const size_t slot = order ? 2 - k : k;
        for (auto& s : sync.add(slot, {seq, static_cast<int64_t>(seq)},
                                std::to_string(seq) + "/" + std::to_string(slot))) {
          std::string row =
              std::to_string(s.key.seq) + (s.complete ? " complete:" : " incomplete:");
          for (const auto& item : s.items) row += " " + *item;
          got.push_back(row);
        }
      }
    }
    results.push_back(got);
  }
  ASSERT_EQ(results[0].size(), 5u);
  EXPECT_EQ(results[0], results[1]);
  EXPECT_EQ(results[0][2], "2 complete: 2/0 2/1 2/2");
}

}  // namespace
}  // namespace modelcap
