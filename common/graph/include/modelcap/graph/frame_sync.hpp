// Frame sets from several streams (ROS message_filters' exact-time policy, bounded): the
// messages of one moment (one header.seq and header.stamp_ns) across views and kinds
// (silhouette/front, features/left, camera/back/image, ...) gathered into one set.
//
// Each stream is a slot. A set is complete when every required slot has its message; it is
// then handed out at once, with the optional slots that have arrived. A set waits at most
// until `maxPending` newer sets have started: then it is handed out incomplete, with the
// slots it misses named, so nothing waits for a lost message for ever and at most maxPending
// sets are held. A message for a set already handed out or older than the newest one handed
// out (late: by stamp, then seq), or a second one for a slot of a pending set, is counted and
// dropped. Sets come out in the order they complete.
// Output is a function of the input order alone (no clock), so a replay gives the same sets.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "modelcap/core/status.hpp"

namespace modelcap {

// The moment a message belongs to.
struct FrameKey {
  uint64_t seq = 0;
  int64_t stampNs = 0;
  bool operator==(const FrameKey& o) const { return seq == o.seq && stampNs == o.stampNs; }
};

template <typename Item>
class FrameSetSync {
 public:
  struct Set {
    FrameKey key;
    std::vector<std::optional<Item>> items;  // by slot
    bool complete = false;
    std::vector<size_t> missing;  // required slots without a message (incomplete sets)
  };
  struct Counters {
    uint64_t complete = 0, incomplete = 0, late = 0, duplicates = 0;
  };

  // `required[i]`: slot i must be present for a set to be complete. maxPending >= 1.
  FrameSetSync(std::vector<bool> required, size_t maxPending)
      : required_(std::move(required)), maxPending_(maxPending) {
    MC_CHECK(maxPending_ >= 1, "FrameSetSync: maxPending must be >= 1");
    MC_CHECK(!required_.empty(), "FrameSetSync: no slots");
  }

  size_t slots() const { return required_.size(); }
  size_t pending() const { return pending_.size(); }
  const Counters& counters() const { return counters_; }

  // Adds the message of `slot` for `key`; returns the sets this completes or pushes out.
  std::vector<Set> add(size_t slot, const FrameKey& key, Item item) {
    MC_CHECK(slot < required_.size(), "FrameSetSync: slot out of range");
    std::vector<Set> out;
    // Late: a set already handed out, or one older than the newest handed out that is not
    // waiting (it would push newer, waiting sets out).
    if (isDone(key) || (newestReleased_ && older(key, *newestReleased_) && !isPending(key))) {
      ++counters_.late;
      return out;
    }
    auto it = pending_.begin();
    for (; it != pending_.end(); ++it) {
      if (it->key == key) break;
    }
    if (it == pending_.end()) {
      Set s;
      s.key = key;
      s.items.resize(required_.size());
      pending_.push_back(std::move(s));
      it = std::prev(pending_.end());
      // The oldest sets have waited for maxPending newer ones: out, incomplete.
      while (pending_.size() > maxPending_) {
        out.push_back(release(pending_.begin(), false));
        it = std::prev(pending_.end());
      }
    }
    if (it->items[slot]) {
      ++counters_.duplicates;
      return out;
    }
    it->items[slot] = std::move(item);
    if (isComplete(*it)) out.push_back(release(it, true));
    return out;
  }

  // Forgets the pending sets (a consumer that needs no more sets for now), not counted.
  void clear() { pending_.clear(); }

  // Every pending set, oldest first, incomplete (end of a stream).
  std::vector<Set> flush() {
    std::vector<Set> out;
    while (!pending_.empty()) out.push_back(release(pending_.begin(), false));
    return out;
  }

 private:
  bool isComplete(const Set& s) const {
    for (size_t i = 0; i < required_.size(); ++i) {
      if (required_[i] && !s.items[i]) return false;
    }
    return true;
  }
  static bool older(const FrameKey& a, const FrameKey& b) {
    return a.stampNs != b.stampNs ? a.stampNs < b.stampNs : a.seq < b.seq;
  }
  bool isPending(const FrameKey& key) const {
    for (const auto& s : pending_) {
      if (s.key == key) return true;
    }
    return false;
  }
  bool isDone(const FrameKey& key) const {
    for (const auto& k : done_) {
      if (k == key) return true;
    }
    return false;
  }
  Set release(typename std::deque<Set>::iterator it, bool complete) {
    Set s = std::move(*it);
    pending_.erase(it);
    s.complete = complete;
    if (!complete) {
      for (size_t i = 0; i < required_.size(); ++i) {
        if (required_[i] && !s.items[i]) s.missing.push_back(i);
      }
      ++counters_.incomplete;
    } else {
      ++counters_.complete;
    }
    done_.push_back(s.key);
    if (!newestReleased_ || older(*newestReleased_, s.key)) newestReleased_ = s.key;
    while (done_.size() > 4 * maxPending_ + 16) done_.pop_front();
    return s;
  }

  std::vector<bool> required_;
  size_t maxPending_;
  std::deque<Set> pending_;  // oldest first
  std::deque<FrameKey> done_;
  std::optional<FrameKey> newestReleased_;
  Counters counters_;
};

}  // namespace modelcap
