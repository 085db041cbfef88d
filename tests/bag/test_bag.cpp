// Writer/reader round trips, filtering, ordering, truncation and recovery.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <random>

#include "bag_test_util.hpp"
#include "modelcap/bag/crc32.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/recover.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/core/files.hpp"

using namespace modelcap;
using namespace modelcap::bag;
using namespace modelcap::bag::testing;

namespace {
std::string tempPath(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / "modelcap_test_bag";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

}  // namespace

TEST(BagCrc, MatchesKnownValueAndPortable) {
  EXPECT_EQ(crc32("123456789"), 0xCBF43926u);
  std::mt19937 rng(1);
  std::string buf(100000, '\0');
  for (auto& c : buf) c = static_cast<char>(rng());
  // Lengths around every path's thresholds (table, 16/64-byte PCLMUL, 256-byte VPCLMULQDQ
  // folds), at aligned and odd start addresses.
  for (size_t len : {0,   1,   15,  16,  63,   64,   127,  128,  129,  255,        256,  511,
                     512, 513, 767, 768, 1000, 1023, 1024, 1041, 4097, 65536 + 48, 99999}) {
    EXPECT_EQ(crc32Update(0, buf.data(), len), internal::crc32Portable(0, buf.data(), len)) << len;
    EXPECT_EQ(crc32Update(7, buf.data() + 3, len), internal::crc32Portable(7, buf.data() + 3, len))
        << len;
    for (size_t split : {size_t{0}, len / 3, len}) {
      uint32_t a = crc32Update(0, buf.data(), split);
      uint32_t b = crc32Update(0, buf.data() + split, len - split);
      EXPECT_EQ(crc32Combine(a, b, len - split), crc32Update(0, buf.data(), len));
      EXPECT_EQ(crc32Update(a, buf.data() + split, len - split), crc32Update(0, buf.data(), len));
    }
  }
}

TEST(BagBuffer, GrowsWithoutLosingBytesAndKeepsCapacity) {
  ByteBuffer b;
  EXPECT_TRUE(b.empty());
  b.append("abc", 3);
  b.resize(2);
  EXPECT_EQ(b.view(), "ab");
  // Large sizes are mapped (huge pages): content survives growth across that boundary.
  std::string big(5u << 20, '\0');
  for (size_t i = 0; i < big.size(); ++i) big[i] = static_cast<char>(i * 13 + (i >> 11));
  b.append(big.data(), big.size());
  ASSERT_EQ(b.size(), big.size() + 2);
  EXPECT_EQ(b.view().substr(0, 2), "ab");
  EXPECT_TRUE(b.view().substr(2) == big);
  const size_t cap = b.capacity();
  b.clear();
  b.resizeForOverwrite(100);
  EXPECT_EQ(b.capacity(), cap);
  ByteBuffer moved(std::move(b));
  EXPECT_EQ(moved.capacity(), cap);
  EXPECT_EQ(b.capacity(), 0u);  // NOLINT(bugprone-use-after-move): moved-from is empty
  ByteBuffer other;
  other.append("xy", 2);
  other.swap(moved);
  EXPECT_EQ(moved.view(), "xy");
  EXPECT_EQ(other.size(), 100u);
}

class BagRoundTrip : public ::testing::TestWithParam<Compression> {};

TEST_P(BagRoundTrip, IndexedAndStreamingAgree) {
  std::vector<Sample> written;
  std::string bytes = makeBag(GetParam(), 2000, 500, &written);
  ASSERT_FALSE(bytes.empty());
  auto r = McapReader::open(std::make_unique<MemorySource>(bytes));
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  auto& reader = *r.value();
  EXPECT_TRUE(reader.indexed());
  EXPECT_EQ(reader.schemas().size(), 2u);
  EXPECT_EQ(reader.channels().size(), 3u);
  EXPECT_EQ(reader.statistics().messageCount, 500u);
  EXPECT_GT(reader.statistics().chunkCount, 10u);
  for (const auto& c : reader.chunkIndexes()) EXPECT_EQ(c.compression, compressionName(GetParam()));
  // Expected order: log time, then write order.
  std::vector<size_t> order(written.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return written[a].logTime < written[b].logTime; });
  size_t i = 0;
  Status s = reader.forEach({}, [&](const MessageView& m) {
    const Sample& e = written[order[i++]];
    EXPECT_EQ(m.message.sequence, e.sequence);
    EXPECT_EQ(m.message.logTime, e.logTime);
    EXPECT_EQ(m.message.publishTime, e.logTime + 1);
    EXPECT_EQ(m.message.data, e.data);
    EXPECT_EQ(m.message.channelId, e.channel);
    EXPECT_NE(m.channel, nullptr);
    return true;
  });
  ASSERT_TRUE(s.isOk()) << s.toString();
  EXPECT_EQ(i, written.size());
  // The same without copies: payloads viewed in the cursor's chunk buffers, which are
  // recycled while chunks overlap in time (these do: random times over many chunks).
  i = 0;
  s = reader.forEachBorrowed({}, [&](const BorrowedMessage& m) {
    const Sample& e = written[order[i++]];
    EXPECT_EQ(m.message.sequence, e.sequence);
    EXPECT_EQ(m.message.logTime, e.logTime);
    EXPECT_EQ(m.message.publishTime, e.logTime + 1);
    EXPECT_EQ(m.message.data, e.data);
    EXPECT_EQ(m.message.channelId, e.channel);
    EXPECT_NE(m.channel, nullptr);
    return true;
  });
  ASSERT_TRUE(s.isOk()) << s.toString();
  EXPECT_EQ(i, written.size());
  size_t streamed = 0;
  ASSERT_TRUE(streamAll(bytes, &streamed).isOk());
  EXPECT_EQ(streamed, written.size());
  BagInfo info = reader.info();
  EXPECT_EQ(info.messageCount, 500u);
  ASSERT_EQ(info.topics.size(), 3u);
  EXPECT_EQ(info.topics[0].topic, "/camera/front/image");
  EXPECT_EQ(info.topics[0].schemaName, "modelcap.msgs.Image");
  uint64_t total = 0;
  for (const auto& t : info.topics) total += t.messageCount;
  EXPECT_EQ(total, 500u);
  EXPECT_EQ(info.fileBytes, bytes.size());
}

INSTANTIATE_TEST_SUITE_P(AllCodecs, BagRoundTrip,
                         ::testing::Values(Compression::kNone, Compression::kLz4,
                                           Compression::kZstd),
                         [](const auto& info) {
                           return std::string(info.param == Compression::kNone  ? "none"
                                              : info.param == Compression::kLz4 ? "lz4"
                                                                                : "zstd");
                         });

TEST(Bag, FiltersByTopicAndTime) {
  std::vector<Sample> written;
  std::string bytes = makeBag(Compression::kZstd, 1500, 400, &written);
  auto r = McapReader::open(std::make_unique<MemorySource>(bytes));
  ASSERT_TRUE(r.isOk());
  ReadFilter f;
  f.topics = {"/pose", "/log"};
  f.startNs = 1100;
  f.endNs = 1300;
  std::vector<uint32_t> expected;
  std::vector<size_t> order(written.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return written[a].logTime < written[b].logTime; });
  for (size_t i : order) {
    const auto& s = written[i];
    if (s.channel != 1 && s.logTime >= 1100 && s.logTime < 1300) expected.push_back(s.sequence);
  }
  std::vector<uint32_t> got;
  ASSERT_TRUE(r.value()
                  ->forEach(f,
                            [&](const MessageView& m) {
                              EXPECT_NE(m.channel->topic, "/camera/front/image");
                              got.push_back(m.message.sequence);
                              return true;
                            })
                  .isOk());
  EXPECT_EQ(got, expected);
  EXPECT_FALSE(expected.empty());
  ReadFilter none;
  none.topics = {"/nope"};
  size_t n = 0;
  ASSERT_TRUE(r.value()->forEach(none, [&](const MessageView&) { return ++n, true; }).isOk());
  EXPECT_EQ(n, 0u);
}

TEST(Bag, EqualTimestampsKeepFileOrderAcrossChunks) {
  auto sink = std::make_unique<MemorySink>();
  MemorySink* mem = sink.get();
  WriterOptions o;
  o.chunkSize = 100;  // several chunks share a time
  auto w = McapWriter::open(std::move(sink), o).value();
  uint16_t a = w->addChannel("/a", 0, "raw").value();
  uint16_t b = w->addChannel("/b", 0, "raw").value();
  for (uint32_t i = 0; i < 60; ++i) {
    ASSERT_TRUE(w->write(i % 2 ? a : b, i, i < 30 ? 50 : 40, 0, std::string(30, 'x')).isOk());
  }
  ASSERT_TRUE(w->close().isOk());
  auto r = McapReader::open(std::make_unique<MemorySource>(mem->bytes())).value();
  std::vector<uint32_t> seq;
  ASSERT_TRUE(r->forEach({}, [&](const MessageView& m) {
                 return seq.push_back(m.message.sequence), true;
               }).isOk());
  std::vector<uint32_t> expected;
  for (uint32_t i = 30; i < 60; ++i) expected.push_back(i);
  for (uint32_t i = 0; i < 30; ++i) expected.push_back(i);
  EXPECT_EQ(seq, expected);
}

TEST(Bag, BigMessagesGetTheirOwnChunkAndFileWorks) {
  const std::string path = tempPath("big.mcap");
  WriterOptions o;
  o.compression = Compression::kNone;
  o.chunkSize = 1000;
  {
    auto w = McapWriter::open(path, o);
    ASSERT_TRUE(w.isOk()) << w.status().toString();
    uint16_t c =
        w.value()->addProtobufTopic("/camera/front/image", "modelcap.msgs.Image", "fds").value();
    std::string frame(5000, '\0');
    for (size_t i = 0; i < frame.size(); ++i) frame[i] = static_cast<char>(i * 7);
    for (uint32_t i = 0; i < 5; ++i)
      ASSERT_TRUE(w.value()->write(c, i, 100 + i, 100 + i, frame).isOk());
    ASSERT_TRUE(w.value()->write(c, 9, 99, 99, "small").isOk());
    ASSERT_TRUE(w.value()->close().isOk());
  }
  auto r = McapReader::open(path);
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_EQ(r.value()->statistics().messageCount, 6u);
  EXPECT_EQ(r.value()->chunkIndexes().size(), 6u);
  std::vector<uint64_t> times;
  ASSERT_TRUE(r.value()
                  ->forEach({},
                            [&](const MessageView& m) {
                              EXPECT_EQ(m.schema->encoding, "protobuf");
                              return times.push_back(m.message.logTime), true;
                            })
                  .isOk());
  EXPECT_EQ(times, (std::vector<uint64_t>{99, 100, 101, 102, 103, 104}));
  auto bytes = readFile(path).value();
  EXPECT_TRUE(streamAll(bytes).isOk());
}

TEST(Bag, SplitsBySizeWithRollingNames) {
  const std::string path = tempPath("split.mcap");
  WriterOptions o;
  o.chunkSize = 500;
  o.splitBytes = 3000;
  auto w = McapWriter::open(path, o).value();
  uint16_t c = w->addChannel("/x", 0, "raw").value();
  for (uint32_t i = 0; i < 200; ++i)
    ASSERT_TRUE(w->write(c, i, i, i, std::string(50, 'a' + i % 26)).isOk());
  ASSERT_TRUE(w->close().isOk());
  ASSERT_GE(w->files().size(), 3u);
  EXPECT_EQ(w->files()[0], tempPath("split_0.mcap"));
  uint64_t total = 0;
  uint32_t nextSeq = 0;
  for (const auto& f : w->files()) {
    auto r = McapReader::open(f);
    ASSERT_TRUE(r.isOk()) << f << ": " << r.status().toString();
    ASSERT_EQ(r.value()->channels().size(), 1u);
    total += r.value()->statistics().messageCount;
    ASSERT_TRUE(r.value()
                    ->forEach({},
                              [&](const MessageView& m) {
                                EXPECT_EQ(m.message.sequence, nextSeq++);
                                return true;
                              })
                    .isOk());
  }
  EXPECT_EQ(total, 200u);
}

TEST(Bag, ErrorsNameOffsetAndKind) {
  std::string bytes = makeBag(Compression::kZstd, 1000, 50);
  {
    std::string bad = bytes;
    bad[0] = 'X';
    Status s = streamAll(bad);
    EXPECT_NE(s.message().find("magic at offset 0"), std::string::npos) << s.toString();
    EXPECT_FALSE(indexedAll(bad).isOk());
  }
  // Flip a byte in the first chunk's compressed payload: CRC or decompression failure.
  auto r = McapReader::open(std::make_unique<MemorySource>(bytes)).value();
  const ChunkIndex ci = r->chunkIndexes()[0];
  std::string bad = bytes;
  bad[ci.chunkStartOffset + ci.chunkLength - 3] ^= 0x55;
  Status s = streamAll(bad);
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("Chunk record at offset " + std::to_string(ci.chunkStartOffset)),
            std::string::npos)
      << s.toString();
  // Unknown compression.
  std::string unk = bytes;
  size_t p = ci.chunkStartOffset + 9 + 28 + 4;  // compression string bytes
  unk[p] = 'Z';
  s = indexedAll(unk);
  EXPECT_NE(s.message().find("unknown compression"), std::string::npos) << s.toString();
  // A length beyond the end of the file.
  std::string len = bytes;
  len[8 + 1 + 5] = 0x7f;
  s = streamAll(len);
  EXPECT_NE(s.message().find("Header record at offset 8"), std::string::npos) << s.toString();
}

TEST(Bag, TruncationAtEveryByteFailsCleanlyAndRecoverKeepsCompleteChunks) {
  std::string bytes = makeBag(Compression::kLz4, 600, 60);
  auto full = McapReader::open(std::make_unique<MemorySource>(bytes)).value();
  std::vector<ChunkIndex> chunks = full->chunkIndexes();
  // Messages per chunk, via the stream reader.
  std::map<uint64_t, size_t> perChunk;
  {
    MemorySource src(bytes);
    StreamReader sr(src);
    StreamRecord rec;
    while (sr.next(rec).value()) {
      if (rec.inChunk && std::holds_alternative<Message>(rec.record)) ++perChunk[rec.offset];
    }
  }
  for (size_t cut = 0; cut < bytes.size(); ++cut) {
    std::string_view prefix(bytes.data(), cut);
    size_t streamed = 0;
    Status s = streamAll(prefix, &streamed);
    ASSERT_FALSE(s.isOk()) << cut;
    ASSERT_EQ(s.code(), StatusCode::kDataLoss);
    ASSERT_NE(s.message().find("offset"), std::string::npos) << s.toString();
    ASSERT_FALSE(indexedAll(prefix).isOk()) << cut;
    size_t expected = 0;
    for (const auto& c : chunks) {
      if (c.chunkStartOffset + c.chunkLength <= cut) expected += perChunk[c.chunkStartOffset];
    }
    ASSERT_EQ(streamed, expected) << cut;
    if (cut < 8) continue;
    MemorySource src(prefix);
    std::string outBytes;
    auto rr = recover(src, std::make_unique<MemorySink>(&outBytes));
    ASSERT_TRUE(rr.isOk()) << cut << ": " << rr.status().toString();
    ASSERT_EQ(rr.value().written.messages, expected) << cut;
    ASSERT_FALSE(rr.value().complete);
    size_t again = 0;
    ASSERT_TRUE(indexedAll(outBytes, &again).isOk()) << cut;
    ASSERT_EQ(again, expected);
  }
}

TEST(Bag, RecoverFileCutInTheMiddleOfAChunk) {
  // A writer "killed" mid-chunk: the file ends half-way through the last chunk record.
  std::string bytes = makeBag(Compression::kZstd, 800, 120);
  auto full = McapReader::open(std::make_unique<MemorySource>(bytes)).value();
  const auto& chunks = full->chunkIndexes();
  ASSERT_GE(chunks.size(), 4u);
  const ChunkIndex& victim = chunks[3];
  const std::string in = tempPath("cut.mcap");
  const std::string out = tempPath("cut-recovered.mcap");
  ASSERT_TRUE(writeFileAtomic(in, bytes.substr(0, victim.chunkStartOffset + victim.chunkLength / 2))
                  .isOk());
  auto rr = recover(in, out);
  ASSERT_TRUE(rr.isOk()) << rr.status().toString();
  EXPECT_EQ(rr.value().chunksKept, 3u);
  EXPECT_NE(rr.value().stopReason.find("Chunk record at offset " +
                                       std::to_string(victim.chunkStartOffset)),
            std::string::npos)
      << rr.value().stopReason;
  auto r = McapReader::open(out);
  ASSERT_TRUE(r.isOk());
  EXPECT_TRUE(r.value()->indexed());
  EXPECT_EQ(r.value()->channels().size(), 3u);
  size_t expected = 0;
  {
    MemorySource src(bytes);
    StreamReader sr(src);
    StreamRecord rec;
    while (sr.next(rec).value()) {
      if (rec.inChunk && rec.offset < victim.chunkStartOffset &&
          std::holds_alternative<Message>(rec.record)) {
        ++expected;
      }
    }
  }
  EXPECT_EQ(r.value()->statistics().messageCount, expected);
  EXPECT_EQ(rr.value().written.messages, expected);
}

TEST(Bag, RecoverSkipsADamagedChunkAndKeepsTheRest) {
  std::string bytes = makeBag(Compression::kNone, 800, 120);
  auto full = McapReader::open(std::make_unique<MemorySource>(bytes)).value();
  const ChunkIndex c = full->chunkIndexes()[1];
  bytes[c.chunkStartOffset + c.chunkLength - 5] ^= 1;  // CRC mismatch, framing intact
  MemorySource src(bytes);
  auto rr = recover(src, std::make_unique<MemorySink>());
  ASSERT_TRUE(rr.isOk());
  EXPECT_EQ(rr.value().chunksDropped, 1u);
  EXPECT_EQ(rr.value().chunksKept, full->chunkIndexes().size() - 1);
  EXPECT_FALSE(rr.value().complete);  // something failed its check: not "complete"
  std::string notes;
  for (const auto& n : rr.value().notes) notes += n + "\n";
  EXPECT_NE(notes.find("a chunk dropped"), std::string::npos) << notes;
}

TEST(Bag, RecoverNeverKeepsASchemaThatFailedItsCheck) {
  // One bit flipped in the data section's copy of a schema: the data section fails its CRC;
  // the summary's copy (checked by the footer's CRC) is intact and is the one kept.
  std::string bytes = makeBag(Compression::kZstd, 800, 120);
  const size_t at = bytes.find("pose-descriptor");
  ASSERT_NE(at, std::string::npos);
  ASSERT_NE(bytes.find("pose-descriptor", at + 1), std::string::npos);  // the summary's copy
  bytes[at] ^= 0x20;
  MemorySource src(bytes);
  std::string outBytes;
  auto rr = recover(src, std::make_unique<MemorySink>(&outBytes));
  ASSERT_TRUE(rr.isOk()) << rr.status().toString();
  EXPECT_FALSE(rr->complete);
  EXPECT_EQ(rr->fromSummary, 1u);
  std::string notes;
  for (const auto& n : rr->notes) notes += n + "\n";
  EXPECT_NE(notes.find("data section fails its CRC"), std::string::npos) << notes;
  EXPECT_NE(notes.find("schema 2 'modelcap.msgs.Pose'"), std::string::npos) << notes;
  EXPECT_EQ(outBytes.find("Pose-descriptor"), std::string::npos);  // the flipped bytes: gone
  auto out = McapReader::open(std::make_unique<MemorySource>(outBytes));
  ASSERT_TRUE(out.isOk()) << out.status().toString();
  bool found = false;
  for (const auto& [id, sc] : (*out)->schemas())
    if (sc.name == "modelcap.msgs.Pose") found = sc.data == "pose-descriptor";
  EXPECT_TRUE(found);
  EXPECT_EQ((*out)->info().messageCount, 120u);
}

TEST(Bag, RecoverDropsWhatADamagedDataSectionHoldsOutsideChunksWithoutACopy) {
  // No summary to fall back on: the loose records of a data section that failed its CRC are
  // dropped and counted, not rewritten with fresh CRCs.
  // Written by hand: magic, Header, Schema, Channel, 5 Messages outside chunks, Data End with
  // the data section's CRC, no summary, Footer, magic.
  std::string bytes(kMagic, kMagicSize);
  appendRecord(bytes, Header{"", "test"});
  Schema sc;
  sc.id = 1;
  sc.name = "modelcap.msgs.Pose";
  sc.encoding = "protobuf";
  sc.data = "pose-descriptor";
  appendRecord(bytes, sc);
  Channel ch;
  ch.id = 1;
  ch.schemaId = 1;
  ch.topic = "/pose";
  ch.messageEncoding = "protobuf";
  appendRecord(bytes, ch);
  for (uint32_t i = 0; i < 5; ++i) appendRecord(bytes, Message{1, i, 100 + i, 100 + i, "xyz"});
  appendRecord(bytes, DataEnd{crc32(bytes)});
  appendRecord(bytes, Footer{});
  bytes.append(kMagic, kMagicSize);
  ASSERT_TRUE(McapReader::open(std::make_unique<MemorySource>(bytes)).isOk());
  const size_t at = bytes.find("xyz");
  ASSERT_NE(at, std::string::npos);
  bytes[at] ^= 0x01;
  MemorySource src(bytes);
  std::string outBytes;
  auto rr = recover(src, std::make_unique<MemorySink>(&outBytes));
  ASSERT_TRUE(rr.isOk()) << rr.status().toString();
  EXPECT_FALSE(rr->complete);
  EXPECT_GE(rr->untrustedDropped, 5u);
  EXPECT_EQ(rr->written.messages, 0u);
  EXPECT_EQ(outBytes.find("yyz"), std::string::npos);
}

// A sink that counts the syncs asked of it.
namespace {
class SyncCountingSink : public MemorySink {
 public:
  explicit SyncCountingSink(int* syncs) : syncs_(syncs) {}
  Status sync() override {
    ++*syncs_;
    return flush();
  }

 private:
  int* syncs_;
};
}  // namespace

TEST(Bag, FsyncIntervalSyncsAfterChunksAndAtClose) {
  for (double interval : {0.0, 1e-9}) {
    int syncs = 0;
    WriterOptions o;
    o.chunkSize = 200;
    o.fsyncIntervalSec = interval;
    auto w = McapWriter::open(std::make_unique<SyncCountingSink>(&syncs), o);
    ASSERT_TRUE(w.isOk()) << w.status().toString();
    const uint16_t c = (*w)->addChannel("/x", 0, "json").value();
    for (uint32_t i = 0; i < 20; ++i)
      ASSERT_TRUE((*w)->write(c, i, i, i, std::string(50, 'a')).isOk());
    ASSERT_TRUE((*w)->close().isOk());
    if (interval == 0) {
      EXPECT_EQ(syncs, 0);  // the page cache decides
    } else {
      EXPECT_GE(syncs, static_cast<int>((*w)->summary().chunks) + 1);  // every chunk, and close
    }
  }
  WriterOptions bad;
  bad.fsyncIntervalSec = -1;
  EXPECT_FALSE(bad.validate().isOk());
}
