// MCAP conformance: every file of the MCAP project's conformance suite must stream to exactly
// the records its .json lists (field by field), and indexed reads must agree on messages.
//
// The suite's .mcap files may be stored as Git LFS pointers (text: "version https://git-lfs
// ..."). Then the file is rebuilt from its .json and variant features with the layout of
// the suite's generator (chunked records unpadded, other records padded with 01 ff ff when
// "pad"), and must come out at the pointer's exact size; the stream reader then also checks
// the data-section and summary CRCs listed in the .json, so a rebuilt file is byte-exact.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "modelcap/bag/crc32.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/records.hpp"
#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

using namespace modelcap;
using namespace modelcap::bag;
using json = nlohmann::json;
namespace fs = std::filesystem;

namespace {

// MODELCAP_CONFORMANCE_DIR overrides the default location beside the repository.
const std::string kDir = std::getenv("MODELCAP_CONFORMANCE_DIR")
                             ? std::getenv("MODELCAP_CONFORMANCE_DIR")
                             : MODELCAP_SOURCE_DIR "/../shared/mcap-conformance";

uint64_t num(const json& v) {
  return std::stoull(v.get<std::string>());
}
std::string bytesOf(const json& v) {
  std::string s;
  for (const auto& b : v) s.push_back(static_cast<char>(std::stoi(b.get<std::string>())));
  return s;
}
json bytesJson(const std::string& s) {
  json a = json::array();
  for (unsigned char c : s) a.push_back(std::to_string(c));
  return a;
}
StringMap strMap(const json& v) {
  StringMap m;
  for (auto it = v.begin(); it != v.end(); ++it) m[it.key()] = it.value().get<std::string>();
  return m;
}
std::map<uint16_t, uint64_t> u16Map(const json& v) {
  std::map<uint16_t, uint64_t> m;
  for (auto it = v.begin(); it != v.end(); ++it) {
    m[static_cast<uint16_t>(std::stoul(it.key()))] = num(it.value());
  }
  return m;
}
template <typename M>
json mapJson(const M& m) {
  json o = json::object();
  for (const auto& [k, v] : m) {
    if constexpr (std::is_same_v<M, StringMap>) {
      o[k] = v;
    } else {
      o[std::to_string(k)] = std::to_string(v);
    }
  }
  return o;
}

// The record as the suite's JSON shows it: {"type":..., "fields": {name: value}}.
json toJson(const Record& record) {
  json f = json::object();
  std::string type = opcodeName(opcodeOf(record));
  auto n = [](uint64_t v) { return std::to_string(v); };
  std::visit(
      [&](const auto& r) {
        using T = std::decay_t<decltype(r)>;
        if constexpr (std::is_same_v<T, Header>) {
          f = {{"profile", r.profile}, {"library", r.library}};
        } else if constexpr (std::is_same_v<T, Footer>) {
          f = {{"summary_start", n(r.summaryStart)},
               {"summary_offset_start", n(r.summaryOffsetStart)},
               {"summary_crc", n(r.summaryCrc)}};
        } else if constexpr (std::is_same_v<T, Schema>) {
          f = {{"id", n(r.id)},
               {"name", r.name},
               {"encoding", r.encoding},
               {"data", bytesJson(r.data)}};
        } else if constexpr (std::is_same_v<T, Channel>) {
          f = {{"id", n(r.id)},
               {"schema_id", n(r.schemaId)},
               {"topic", r.topic},
               {"message_encoding", r.messageEncoding},
               {"metadata", mapJson(r.metadata)}};
        } else if constexpr (std::is_same_v<T, Message>) {
          f = {{"channel_id", n(r.channelId)},
               {"sequence", n(r.sequence)},
               {"log_time", n(r.logTime)},
               {"publish_time", n(r.publishTime)},
               {"data", bytesJson(r.data)}};
        } else if constexpr (std::is_same_v<T, ChunkIndex>) {
          f = {{"message_start_time", n(r.messageStartTime)},
               {"message_end_time", n(r.messageEndTime)},
               {"chunk_start_offset", n(r.chunkStartOffset)},
               {"chunk_length", n(r.chunkLength)},
               {"message_index_offsets", mapJson(r.messageIndexOffsets)},
               {"message_index_length", n(r.messageIndexLength)},
               {"compression", r.compression},
               {"compressed_size", n(r.compressedSize)},
               {"uncompressed_size", n(r.uncompressedSize)}};
        } else if constexpr (std::is_same_v<T, Attachment>) {
          f = {{"log_time", n(r.logTime)},
               {"create_time", n(r.createTime)},
               {"name", r.name},
               {"media_type", r.mediaType},
               {"data", bytesJson(r.data)}};
        } else if constexpr (std::is_same_v<T, AttachmentIndex>) {
          f = {{"offset", n(r.offset)},      {"length", n(r.length)},
               {"log_time", n(r.logTime)},   {"create_time", n(r.createTime)},
               {"data_size", n(r.dataSize)}, {"name", r.name},
               {"media_type", r.mediaType}};
        } else if constexpr (std::is_same_v<T, Statistics>) {
          f = {{"message_count", n(r.messageCount)},
               {"schema_count", n(r.schemaCount)},
               {"channel_count", n(r.channelCount)},
               {"attachment_count", n(r.attachmentCount)},
               {"metadata_count", n(r.metadataCount)},
               {"chunk_count", n(r.chunkCount)},
               {"message_start_time", n(r.messageStartTime)},
               {"message_end_time", n(r.messageEndTime)},
               {"channel_message_counts", mapJson(r.channelMessageCounts)}};
        } else if constexpr (std::is_same_v<T, Metadata>) {
          f = {{"name", r.name}, {"metadata", mapJson(r.metadata)}};
        } else if constexpr (std::is_same_v<T, MetadataIndex>) {
          f = {{"offset", n(r.offset)}, {"length", n(r.length)}, {"name", r.name}};
        } else if constexpr (std::is_same_v<T, SummaryOffset>) {
          f = {{"group_opcode", n(r.groupOpcode)},
               {"group_start", n(r.groupStart)},
               {"group_length", n(r.groupLength)}};
        } else if constexpr (std::is_same_v<T, DataEnd>) {
          f = {{"data_section_crc", n(r.dataSectionCrc)}};
        }
      },
      record);
  return {{"type", type}, {"fields", f}};
}

// Record from the suite's JSON (fields as [name, value] pairs).
Record fromJson(const json& r) {
  const std::string t = r["type"];
  json f = json::object();
  for (const auto& p : r["fields"]) f[p[0].get<std::string>()] = p[1];
  if (t == "Header") return Header{f["profile"], f["library"]};
  if (t == "Footer") {
    return Footer{num(f["summary_start"]), num(f["summary_offset_start"]),
                  static_cast<uint32_t>(num(f["summary_crc"]))};
  }
  if (t == "Schema") {
    return Schema{static_cast<uint16_t>(num(f["id"])), f["name"], f["encoding"],
                  bytesOf(f["data"])};
  }
  if (t == "Channel") {
    return Channel{static_cast<uint16_t>(num(f["id"])), static_cast<uint16_t>(num(f["schema_id"])),
                   f["topic"], f["message_encoding"], strMap(f["metadata"])};
  }
  if (t == "Message") {
    return Message{static_cast<uint16_t>(num(f["channel_id"])),
                   static_cast<uint32_t>(num(f["sequence"])), num(f["log_time"]),
                   num(f["publish_time"]), bytesOf(f["data"])};
  }
  if (t == "ChunkIndex") {
    return ChunkIndex{num(f["message_start_time"]),
                      num(f["message_end_time"]),
                      num(f["chunk_start_offset"]),
                      num(f["chunk_length"]),
                      u16Map(f["message_index_offsets"]),
                      num(f["message_index_length"]),
                      f["compression"],
                      num(f["compressed_size"]),
                      num(f["uncompressed_size"])};
  }
  if (t == "Attachment") {
    Attachment a{num(f["log_time"]), num(f["create_time"]), f["name"],
                 f["media_type"],    bytesOf(f["data"]),    0};
    std::string tmp;
    appendRecord(tmp, a);
    a.crc =
        crc32(std::string_view(tmp).substr(kRecordPrefixSize, tmp.size() - kRecordPrefixSize - 4));
    return a;
  }
  if (t == "AttachmentIndex") {
    return AttachmentIndex{num(f["offset"]),      num(f["length"]),    num(f["log_time"]),
                           num(f["create_time"]), num(f["data_size"]), f["name"],
                           f["media_type"]};
  }
  if (t == "Statistics") {
    return Statistics{num(f["message_count"]),
                      static_cast<uint16_t>(num(f["schema_count"])),
                      static_cast<uint32_t>(num(f["channel_count"])),
                      static_cast<uint32_t>(num(f["attachment_count"])),
                      static_cast<uint32_t>(num(f["metadata_count"])),
                      static_cast<uint32_t>(num(f["chunk_count"])),
                      num(f["message_start_time"]),
                      num(f["message_end_time"]),
                      u16Map(f["channel_message_counts"])};
  }
  if (t == "Metadata") return Metadata{f["name"], strMap(f["metadata"])};
  if (t == "MetadataIndex") return MetadataIndex{num(f["offset"]), num(f["length"]), f["name"]};
  if (t == "SummaryOffset") {
    return SummaryOffset{static_cast<uint8_t>(num(f["group_opcode"])), num(f["group_start"]),
                         num(f["group_length"])};
  }
  if (t == "DataEnd") return DataEnd{static_cast<uint32_t>(num(f["data_section_crc"]))};
  ADD_FAILURE() << "unknown record type " << t;
  return UnknownRecord{};
}

// Rebuilds a suite file from its JSON: see the file comment.
std::string rebuild(const json& spec) {
  std::set<std::string> features;
  for (const auto& f : spec["meta"]["variant"]["features"]) features.insert(f);
  const bool chunked = features.count("ch") > 0;
  const bool indexes = features.count("mx") > 0;
  const std::string pad = features.count("pad") ? std::string("\x01\xff\xff", 3) : std::string();
  std::string out(kMagic, kMagicSize);
  std::vector<Record> chunk;
  auto flush = [&] {
    if (chunk.empty()) return;
    std::string records;
    std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> index;
    uint64_t start = UINT64_MAX;
    uint64_t end = 0;
    for (const auto& r : chunk) {
      if (const auto* m = std::get_if<Message>(&r)) {
        index[m->channelId].emplace_back(m->logTime, records.size());
        start = std::min(start, m->logTime);
        end = std::max(end, m->logTime);
      }
      appendRecord(records, r);
    }
    if (start == UINT64_MAX) start = 0;
    Chunk c{start, end, records.size(), crc32(records), "", records};
    appendRecord(out, c);
    if (indexes) {
      for (const auto& [ch, entries] : index) appendRecord(out, MessageIndex{ch, entries}, pad);
    }
    chunk.clear();
  };
  bool dataEnded = false;
  for (const auto& r : spec["records"]) {
    Record rec = fromJson(r);
    const uint8_t op = opcodeOf(rec);
    if (chunked && !dataEnded && (op == 0x03 || op == 0x04 || op == 0x05)) {
      chunk.push_back(std::move(rec));
      continue;
    }
    flush();
    if (op == 0x0F) dataEnded = true;
    const bool padded = op != 0x05 && op != 0x02 && op != 0x0F;
    appendRecord(out, rec, padded ? pad : std::string());
    if (op == 0x02) out.append(kMagic, kMagicSize);
  }
  return out;
}

// SHA-256 (FIPS 180-4) of `data`, lowercase hex: the rebuilt files are checked against the
// LFS pointers' oid.
std::string sha256Hex(const std::string& data) {
  static const uint32_t k[64] = {
      0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
      0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
      0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
      0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
      0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
      0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
      0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
      0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
      0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
      0xc67178f2};
  uint32_t h[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                   0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  std::string m = data;
  const uint64_t bits = static_cast<uint64_t>(data.size()) * 8;
  m.push_back(static_cast<char>(0x80));
  while (m.size() % 64 != 56) m.push_back(0);
  for (int i = 7; i >= 0; --i) m.push_back(static_cast<char>((bits >> (8 * i)) & 0xff));
  auto rotr = [](uint32_t x, int n) { return (x >> n) | (x << (32 - n)); };
  for (size_t off = 0; off < m.size(); off += 64) {
    uint32_t w[64];
    for (int i = 0; i < 16; ++i) {
      const auto* b = reinterpret_cast<const unsigned char*>(m.data() + off + 4 * i);
      w[i] = (uint32_t(b[0]) << 24) | (uint32_t(b[1]) << 16) | (uint32_t(b[2]) << 8) | b[3];
    }
    for (int i = 16; i < 64; ++i) {
      const uint32_t s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >> 3);
      const uint32_t s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >> 10);
      w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4], f = h[5], g = h[6], hh = h[7];
    for (int i = 0; i < 64; ++i) {
      const uint32_t t1 =
          hh + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + k[i] + w[i];
      const uint32_t t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
      hh = g;
      g = f;
      f = e;
      e = d + t1;
      d = c;
      c = b;
      b = a;
      a = t1 + t2;
    }
    h[0] += a;
    h[1] += b;
    h[2] += c;
    h[3] += d;
    h[4] += e;
    h[5] += f;
    h[6] += g;
    h[7] += hh;
  }
  std::string hex;
  char buf[9];
  for (uint32_t v : h) {
    std::snprintf(buf, sizeof buf, "%08x", v);
    hex += buf;
  }
  return hex;
}

}  // namespace

TEST(BagConformance, Sha256IsTheStandardOne) {
  EXPECT_EQ(sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256Hex(std::string(1000, 'a')),
            "41edece42d63e8d9bf515a9ba6932e1c20cbc9f5a5d134645adb5db1b9737ea3");
}

TEST(BagConformance, StreamedRecordsAndIndexedMessagesMatchTheSuite) {
  if (!fs::is_directory(kDir)) GTEST_SKIP() << kDir << " not found";
  std::vector<fs::path> specs;
  for (const auto& e : fs::recursive_directory_iterator(kDir)) {
    if (e.path().extension() == ".json") specs.push_back(e.path());
  }
  std::sort(specs.begin(), specs.end());
  ASSERT_GT(specs.size(), 0u);
  int passed = 0;
  int rebuilt = 0;
  for (const auto& specPath : specs) {
    SCOPED_TRACE(specPath.filename().string());
    const json spec = json::parse(readFile(specPath.string()).value());
    fs::path mcapPath = specPath;
    mcapPath.replace_extension(".mcap");
    auto raw = readFile(mcapPath.string());
    ASSERT_TRUE(raw.isOk()) << raw.status().toString();
    std::string bytes = raw.value();
    if (startsWith(bytes, "version https://git-lfs")) {
      auto pos = bytes.find("\nsize ");
      ASSERT_NE(pos, std::string::npos);
      const uint64_t size = std::stoull(bytes.substr(pos + 6));
      const auto oidAt = bytes.find("oid sha256:");
      ASSERT_NE(oidAt, std::string::npos);
      const std::string oid = bytes.substr(oidAt + 11, 64);
      bytes = rebuild(spec);
      ASSERT_EQ(bytes.size(), size) << "rebuilt file differs from the LFS pointer's size";
      ASSERT_EQ(sha256Hex(bytes), oid) << "rebuilt file differs from the LFS pointer's bytes";
      ++rebuilt;
    }
    // MODELCAP_CONFORMANCE_DUMP=DIR writes the (rebuilt) files there, e.g. to seed the
    // fuzzer's corpus (see the README, "Bags").
    if (const char* dump = std::getenv("MODELCAP_CONFORMANCE_DUMP")) {
      fs::create_directories(dump);
      const std::string name =
          str(specPath.parent_path().filename().string(), "-", specPath.stem().string(), ".mcap");
      std::FILE* f = std::fopen((fs::path(dump) / name).c_str(), "wb");
      ASSERT_NE(f, nullptr) << dump;
      std::fwrite(bytes.data(), 1, bytes.size(), f);
      std::fclose(f);
    }
    // Streamed records, without Chunk and Message Index (the suite lists their contents).
    json got = json::array();
    std::vector<Message> streamed;
    {
      MemorySource src(bytes);
      StreamReader reader(src);
      StreamRecord rec;
      for (;;) {
        auto r = reader.next(rec);
        ASSERT_TRUE(r.isOk()) << r.status().toString();
        if (!*r) break;
        const uint8_t op = opcodeOf(rec.record);
        if (op == 0x06 || op == 0x07) continue;
        if (op == 0x05) streamed.push_back(std::get<Message>(rec.record));
        got.push_back(toJson(rec.record));
      }
    }
    json expected = json::array();
    for (const auto& r : spec["records"]) {
      json f = json::object();
      for (const auto& p : r["fields"]) f[p[0].get<std::string>()] = p[1];
      expected.push_back({{"type", r["type"]}, {"fields", f}});
    }
    ASSERT_EQ(got.size(), expected.size());
    for (size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i], expected[i])
          << "record " << i << ": got " << got[i].dump() << "\nexpected " << expected[i].dump();
    }
    // Indexed reads: the same messages, in log-time order (stable).
    auto reader = McapReader::open(std::make_unique<MemorySource>(bytes));
    ASSERT_TRUE(reader.isOk()) << reader.status().toString();
    std::stable_sort(streamed.begin(), streamed.end(),
                     [](const Message& a, const Message& b) { return a.logTime < b.logTime; });
    // What every verb reads: the channels (and their schemas) of the file, whether or not its
    // summary repeats them, and the counts of `bag info`.
    std::map<uint16_t, std::string> topicOf;
    std::set<uint16_t> schemaIds;
    for (const auto& r : spec["records"]) {
      json f = json::object();
      for (const auto& p : r["fields"]) f[p[0].get<std::string>()] = p[1];
      if (r["type"] == "Channel")
        topicOf[static_cast<uint16_t>(std::stoul(f["id"].get<std::string>()))] =
            f["topic"].get<std::string>();
      if (r["type"] == "Schema")
        schemaIds.insert(static_cast<uint16_t>(std::stoul(f["id"].get<std::string>())));
    }
    const BagInfo info = reader.value()->info();
    EXPECT_EQ(info.messageCount, streamed.size());
    std::set<uint16_t> withMessages;
    for (const auto& m : streamed) withMessages.insert(m.channelId);
    EXPECT_GE(info.topics.size(), withMessages.size());
    size_t i = 0;
    Status s = reader.value()->forEach({}, [&](const MessageView& m) {
      EXPECT_LT(i, streamed.size());
      EXPECT_NE(m.channel, nullptr);
      if (m.channel) {
        EXPECT_EQ(m.channel->id, m.message.channelId);
        EXPECT_EQ(m.channel->topic, topicOf[m.message.channelId]);
        if (m.channel->schemaId != 0 && schemaIds.count(m.channel->schemaId))
          EXPECT_NE(m.schema, nullptr);
      }
      if (i < streamed.size()) {
        EXPECT_EQ(m.message.channelId, streamed[i].channelId);
        EXPECT_EQ(m.message.sequence, streamed[i].sequence);
        EXPECT_EQ(m.message.logTime, streamed[i].logTime);
        EXPECT_EQ(m.message.data, streamed[i].data);
      }
      ++i;
      return true;
    });
    ASSERT_TRUE(s.isOk()) << s.toString();
    ASSERT_EQ(i, streamed.size());
    // The verbs' own reading paths, on the file as a user has it: `bag info` counts what the
    // stream holds; `bag cat` prints every message (undecoded, with the reason, when its
    // schema is not Protobuf).
    {
      const fs::path tmp =
          fs::temp_directory_path() / str("modelcap-conformance-", ::getpid(), ".mcap");
      std::FILE* f = std::fopen(tmp.c_str(), "wb");
      ASSERT_NE(f, nullptr);
      std::fwrite(bytes.data(), 1, bytes.size(), f);
      std::fclose(f);
      auto text = bagtools::describeBag(tmp.string());
      ASSERT_TRUE(text.isOk()) << text.status().toString();
      EXPECT_NE(text->find(str("messages:    ", streamed.size(), "\n")), std::string::npos)
          << *text;
      std::FILE* sink = std::fopen("/dev/null", "w");
      auto printed = bagtools::catBag(tmp.string(), {}, true, sink);
      std::fclose(sink);
      ASSERT_TRUE(printed.isOk()) << printed.status().toString();
      EXPECT_EQ(*printed, streamed.size());
      fs::remove(tmp);
    }
    if (::testing::Test::HasFailure()) return;  // the first file that fails, alone
    ++passed;
  }
  std::printf("conformance: %d of %zu files pass (%d rebuilt from LFS pointers)\n", passed,
              specs.size(), rebuilt);
  EXPECT_EQ(passed, static_cast<int>(specs.size()));
}
