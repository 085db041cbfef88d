// modelcap_bagtools without sockets: recording, info, cat, export (images), recover, damage.
#include <google/protobuf/descriptor.pb.h>
#include <google/protobuf/dynamic_message.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "header.pb.h"
#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/type_support.hpp"

using namespace modelcap;
using namespace modelcap::bagtools;
namespace fs = std::filesystem;
namespace pb = google::protobuf;

namespace {

fs::path tempDir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / str("modelcap_bagtools_", getpid(), "_", name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string readAll(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}
void writeAll(const fs::path& p, const std::string& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << bytes;
}

IncomingMessage headerMessage(const std::string& bytes, uint64_t seq) {
  IncomingMessage m;
  m.topic = "/chatter";
  m.type = "modelcap.msgs.Header";
  m.descriptorSet = typeInfoOf<msgs::Header>().descriptorSet;
  m.seq = seq;
  m.publishTimeNs = 1000 + static_cast<int64_t>(seq);
  m.receiveTimeNs = 2000000000 + static_cast<int64_t>(seq) * 1000;
  m.data = reinterpret_cast<const uint8_t*>(bytes.data());
  m.size = bytes.size();
  return m;
}

// Records n Header messages (seq 1..n) to `path`; close=false leaves the file as a killed
// recorder would (every completed chunk flushed, no summary).
std::unique_ptr<BagRecorder> recordHeaders(const fs::path& path, int n, uint64_t chunkSize,
                                           bool close = true) {
  RecordOptions o;
  o.path = path.string();
  o.chunkSize = chunkSize;
  auto rec = BagRecorder::open(o);
  EXPECT_TRUE(rec.isOk()) << rec.status().message();
  for (int i = 1; i <= n; ++i) {
    msgs::Header h;
    h.set_seq(static_cast<uint64_t>(i));
    h.set_frame_id("frame");
    std::string bytes = h.SerializeAsString();
    EXPECT_TRUE((*rec)->write(headerMessage(bytes, static_cast<uint64_t>(i))).isOk());
  }
  if (close) {
    EXPECT_TRUE((*rec)->close().isOk());
  }
  return std::move(*rec);
}

// A type known only at run time: bt.Image with a header.stamp_ns.
std::string imageDescriptorSet() {
  pb::FileDescriptorProto f;
  f.set_name("bagtools_test/image.proto");
  f.set_package("bt");
  f.set_syntax("proto3");
  auto* stamp = f.add_message_type();
  stamp->set_name("Stamp");
  auto* s = stamp->add_field();
  s->set_name("stamp_ns"), s->set_number(1), s->set_type(pb::FieldDescriptorProto::TYPE_INT64);
  s->set_label(pb::FieldDescriptorProto::LABEL_OPTIONAL);
  auto* img = f.add_message_type();
  img->set_name("Image");
  auto add = [&](const char* name, int number, pb::FieldDescriptorProto::Type type) {
    auto* fd = img->add_field();
    fd->set_name(name), fd->set_number(number), fd->set_type(type);
    fd->set_label(pb::FieldDescriptorProto::LABEL_OPTIONAL);
    return fd;
  };
  add("header", 1, pb::FieldDescriptorProto::TYPE_MESSAGE)->set_type_name(".bt.Stamp");
  add("width", 2, pb::FieldDescriptorProto::TYPE_UINT32);
  add("height", 3, pb::FieldDescriptorProto::TYPE_UINT32);
  add("encoding", 4, pb::FieldDescriptorProto::TYPE_STRING);
  add("data", 5, pb::FieldDescriptorProto::TYPE_BYTES);
  pb::FileDescriptorSet set;
  *set.add_file() = f;
  return set.SerializeAsString();
}

}  // namespace

TEST(BagTools, RecordsInfoAndCat) {
  auto dir = tempDir("info");
  auto path = dir / "a.mcap";
  recordHeaders(path, 50, 256);
  auto info = describeBag(path.string());
  ASSERT_TRUE(info.isOk()) << info.status().message();
  EXPECT_NE(info->find("messages:    50"), std::string::npos) << *info;
  EXPECT_NE(info->find("/chatter  50 msgs  [modelcap.msgs.Header]"), std::string::npos) << *info;
  EXPECT_NE(info->find("summary:     yes"), std::string::npos) << *info;
  EXPECT_NE(info->find("zstd"), std::string::npos) << *info;

  auto reader = bag::McapReader::open(path.string());
  ASSERT_TRUE(reader.isOk());
  uint32_t seq = 0;
  ASSERT_TRUE((*reader)->forEach({}, [&](const bag::MessageView& v) {
    ++seq;
    EXPECT_EQ(v.message.sequence, seq);
    EXPECT_EQ(v.message.logTime, 2000000000ull + seq * 1000ull);
    EXPECT_EQ(v.message.publishTime, 1000ull + seq);  // Header has no header.stamp_ns
    EXPECT_EQ(v.schema->name, "modelcap.msgs.Header");
    return true;
  }).isOk());
  EXPECT_EQ(seq, 50u);

  auto out = dir / "cat.jsonl";
  std::FILE* f = std::fopen(out.c_str(), "w");
  auto n = catBag(path.string(), {"/chatter"}, true, f);
  std::fclose(f);
  ASSERT_TRUE(n.isOk()) << n.status().message();
  EXPECT_EQ(*n, 50u);
  auto lines = split(readAll(out), '\n');
  ASSERT_GE(lines.size(), 50u);
  EXPECT_NE(lines[0].find("\"topic\":\"/chatter\""), std::string::npos) << lines[0];
  EXPECT_NE(lines[0].find("\"frame_id\":\"frame\""), std::string::npos) << lines[0];
  EXPECT_FALSE(catBag(path.string(), {"/nope"}, true, stdout).isOk());
}

TEST(BagTools, StampAndImageExport) {
  auto dir = tempDir("image");
  auto path = dir / "img.mcap";
  const std::string set = imageDescriptorSet();
  DynamicTypes types;
  ASSERT_TRUE(types.addDescriptorSet(set).isOk());
  auto proto = types.prototype("bt.Image");
  ASSERT_TRUE(proto.isOk());
  EXPECT_TRUE(looksLikeImage((*proto)->GetDescriptor()));
  EXPECT_FALSE(looksLikeImage(msgs::Header::descriptor()));
  RecordOptions o;
  o.path = path.string();
  o.compression = bag::Compression::kLz4;
  auto rec = BagRecorder::open(o);
  ASSERT_TRUE(rec.isOk());
  for (int i = 0; i < 3; ++i) {
    std::unique_ptr<pb::Message> m((*proto)->New());
    const pb::Descriptor* d = m->GetDescriptor();
    const pb::Reflection* r = m->GetReflection();
    pb::Message* h = r->MutableMessage(m.get(), d->FindFieldByName("header"));
    h->GetReflection()->SetInt64(h, h->GetDescriptor()->FindFieldByName("stamp_ns"), 5000 + i);
    r->SetUInt32(m.get(), d->FindFieldByName("width"), 2);
    r->SetUInt32(m.get(), d->FindFieldByName("height"), 1);
    r->SetString(m.get(), d->FindFieldByName("encoding"), "rgb8");
    // Pixel 0 red, pixel 1 blue (RGB order).
    r->SetString(m.get(), d->FindFieldByName("data"), std::string("\xff\x00\x00\x00\x00\xff", 6));
    std::string bytes = m->SerializeAsString();
    IncomingMessage in;
    in.topic = "/cam/image";
    in.type = "bt.Image";
    in.descriptorSet = set;
    in.seq = static_cast<uint64_t>(i + 1);
    in.publishTimeNs = 99;
    in.receiveTimeNs = 7000 + i;
    in.data = reinterpret_cast<const uint8_t*>(bytes.data());
    in.size = bytes.size();
    ASSERT_TRUE((*rec)->write(in).isOk());
  }
  ASSERT_TRUE((*rec)->close().isOk());
  auto reader = bag::McapReader::open(path.string());
  ASSERT_TRUE(reader.isOk());
  uint64_t i = 0;
  ASSERT_TRUE((*reader)->forEach({}, [&](const bag::MessageView& v) {
    EXPECT_EQ(v.message.publishTime, 5000 + i);  // from header.stamp_ns
    ++i;
    return true;
  }).isOk());

  auto out = dir / "export";
  auto ex = exportTopic(path.string(), "/cam/image", out.string());
  ASSERT_TRUE(ex.isOk()) << ex.status().message();
  EXPECT_EQ(ex->messages, 3u);
  EXPECT_EQ(ex->images, 3u);
  cv::Mat png = cv::imread((out / "cam_image_000001.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(png.empty());
  EXPECT_EQ(png.cols, 2);
  EXPECT_EQ(png.rows, 1);
  ASSERT_EQ(png.channels(), 3);
  EXPECT_EQ(png.at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 255));  // BGR red
  EXPECT_EQ(png.at<cv::Vec3b>(0, 1), cv::Vec3b(255, 0, 0));  // BGR blue
  auto lines = split(readAll(out / "cam_image.jsonl"), '\n');
  ASSERT_GE(lines.size(), 3u);
  EXPECT_NE(lines[1].find("\"image\":\"cam_image_000001.png\""), std::string::npos) << lines[1];
  EXPECT_NE(lines[1].find("\"data\":\"\""), std::string::npos) << lines[1];  // pixels in the PNG
}

TEST(BagTools, KilledRecorderLosesAtMostTheOpenChunk) {
  auto dir = tempDir("killed");
  auto path = dir / "killed.mcap";
  // Left open: as a SIGKILLed recorder leaves it (the writer never closes).
  auto rec = recordHeaders(path, 200, 512, /*close=*/false);
  const std::string bytes = readAll(path);
  auto killed = dir / "copy.mcap";
  writeAll(killed, bytes);
  // Messages in the complete chunks of the file.
  auto src = bag::FileSource::open(killed.string());
  ASSERT_TRUE(src.isOk());
  bag::StreamReader sr(**src);
  bag::StreamRecord r;
  uint64_t complete = 0;
  while (true) {
    auto n = sr.next(r);
    if (!n || !*n) break;
    if (std::holds_alternative<bag::Message>(r.record)) ++complete;
  }
  EXPECT_GT(complete, 150u);
  EXPECT_LT(complete, 200u);  // the open chunk is not in the file
  auto info = describeBag(killed.string());
  ASSERT_FALSE(info.isOk());
  EXPECT_NE(info.status().message().find("offset"), std::string::npos) << info.status().message();
  EXPECT_NE(info.status().message().find("bag recover"), std::string::npos);

  auto text = recoverBag(killed.string(), (dir / "fixed.mcap").string());
  ASSERT_TRUE(text.isOk()) << text.status().message();
  EXPECT_NE(text->find("kept:"), std::string::npos);
  auto fixed = bag::McapReader::open((dir / "fixed.mcap").string());
  ASSERT_TRUE(fixed.isOk()) << fixed.status().message();
  EXPECT_TRUE((*fixed)->indexed());
  EXPECT_EQ((*fixed)->info().messageCount, complete);
  rec.reset();
}

TEST(BagTools, FlushWritesThePartialChunk) {
  auto dir = tempDir("flush");
  auto path = dir / "f.mcap";
  auto rec = recordHeaders(path, 10, 1 << 20, /*close=*/false);
  auto count = [&] {
    auto src = bag::FileSource::open(path.string());
    EXPECT_TRUE(src.isOk());
    bag::StreamReader sr(**src);
    bag::StreamRecord r;
    uint64_t n = 0;
    for (;;) {
      auto got = sr.next(r);
      if (!got || !*got) break;
      if (std::holds_alternative<bag::Message>(r.record)) ++n;
    }
    return n;
  };
  EXPECT_EQ(count(), 0u);  // all in the open chunk
  ASSERT_TRUE(rec->flush().isOk());
  EXPECT_EQ(count(), 10u);
  ASSERT_TRUE(rec->flush().isOk());  // nothing new: no empty chunk
  ASSERT_TRUE(rec->close().isOk());
  auto reader = bag::McapReader::open(path.string());
  ASSERT_TRUE(reader.isOk());
  EXPECT_EQ((*reader)->info().chunkCount, 1u);
}

TEST(BagTools, DamagedFilesFailWithAnOffset) {
  auto dir = tempDir("damaged");
  auto path = dir / "good.mcap";
  recordHeaders(path, 100, 256);
  const std::string bytes = readAll(path);
  // Cut in the middle.
  writeAll(dir / "cut.mcap", bytes.substr(0, bytes.size() / 2));
  auto info = describeBag((dir / "cut.mcap").string());
  ASSERT_FALSE(info.isOk());
  EXPECT_NE(info.status().message().find("offset"), std::string::npos) << info.status().message();
  // Not MCAP at all.
  writeAll(dir / "junk.mcap", std::string(100, 'x'));
  info = describeBag((dir / "junk.mcap").string());
  ASSERT_FALSE(info.isOk());
  EXPECT_NE(info.status().message().find("not an MCAP file"), std::string::npos)
      << info.status().message();
  EXPECT_EQ(info.status().message().find("recover"), std::string::npos)  // it cannot help
      << info.status().message();
  // Empty.
  writeAll(dir / "empty.mcap", "");
  EXPECT_FALSE(describeBag((dir / "empty.mcap").string()).isOk());
  EXPECT_FALSE(describeBag((dir / "missing.mcap").string()).isOk());
  // A damaged chunk in an indexed file: cat reports it with its offset.
  auto reader = bag::McapReader::open(path.string());
  ASSERT_TRUE(reader.isOk());
  ASSERT_FALSE((*reader)->chunkIndexes().empty());
  std::string flipped = bytes;
  const auto& ci = (*reader)->chunkIndexes()[0];
  flipped[ci.chunkStartOffset + ci.chunkLength - 3] ^= 0x5a;
  writeAll(dir / "flipped.mcap", flipped);
  std::FILE* devnull = std::fopen("/dev/null", "w");
  auto n = catBag((dir / "flipped.mcap").string(), {}, false, devnull);
  std::fclose(devnull);
  ASSERT_FALSE(n.isOk());
  EXPECT_NE(n.status().message().find("offset"), std::string::npos) << n.status().message();
}

TEST(BagTools, FileWithoutSummaryIsStreamed) {
  using namespace modelcap::bag;
  std::string f(kMagic, kMagicSize);
  appendRecord(f, Header{"", "hand-made"});
  const auto& ti = typeInfoOf<msgs::Header>();
  appendRecord(f, Schema{1, ti.name, "protobuf", ti.descriptorSet});
  appendRecord(f, Channel{1, 1, "/chatter", "protobuf", {}});
  msgs::Header h;
  h.set_seq(1);
  appendRecord(f, Message{1, 1, 10, 10, h.SerializeAsString()});
  appendRecord(f, DataEnd{0});
  appendRecord(f, Footer{0, 0, 0});
  f.append(kMagic, kMagicSize);
  auto dir = tempDir("nosummary");
  writeAll(dir / "n.mcap", f);
  auto info = describeBag((dir / "n.mcap").string());
  ASSERT_TRUE(info.isOk()) << info.status().message();
  EXPECT_NE(info->find("read by streaming"), std::string::npos) << *info;
  EXPECT_NE(info->find("/chatter  1 msgs  [modelcap.msgs.Header]"), std::string::npos) << *info;
}

TEST(BagTools, SplitFilesAreEachComplete) {
  auto dir = tempDir("split");
  RecordOptions o;
  o.path = (dir / "s.mcap").string();
  o.chunkSize = 512;
  o.splitBytes = 2048;
  auto rec = BagRecorder::open(o);
  ASSERT_TRUE(rec.isOk()) << rec.status().message();
  msgs::Header h;
  for (int i = 1; i <= 300; ++i) {
    h.set_seq(static_cast<uint64_t>(i));
    std::string bytes = h.SerializeAsString();
    ASSERT_TRUE((*rec)->write(headerMessage(bytes, static_cast<uint64_t>(i))).isOk());
  }
  ASSERT_TRUE((*rec)->close().isOk());
  const auto files = (*rec)->files();
  ASSERT_GT(files.size(), 1u);
  EXPECT_EQ(files[0], (dir / "s_0.mcap").string());
  uint64_t total = 0;
  for (const auto& f : files) {
    auto info = describeBag(f);
    ASSERT_TRUE(info.isOk()) << f << ": " << info.status().message();
    auto reader = bag::McapReader::open(f);
    ASSERT_TRUE(reader.isOk());
    EXPECT_TRUE((*reader)->indexed());
    total += (*reader)->info().messageCount;
  }
  EXPECT_EQ(total, 300u);
}

TEST(BagTools, RemapParsing) {
  auto r = parseRemap("/a:=/b");
  ASSERT_TRUE(r.isOk());
  EXPECT_EQ(r->first, "/a");
  EXPECT_EQ(r->second, "/b");
  EXPECT_FALSE(parseRemap("/a").isOk());
  EXPECT_FALSE(parseRemap(":=/b").isOk());
  EXPECT_EQ(splitPath("dir/x.mcap", 2), "dir/x_2.mcap");
  EXPECT_EQ(formatTime(1500000000ull), "1970-01-01T00:00:01.500000000Z");
}
