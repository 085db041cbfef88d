#include <google/protobuf/descriptor.h>
#include <sys/stat.h>

#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <set>

#include "modelcap/bagtools/bagtools.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::bagtools {

namespace pb = google::protobuf;
namespace fs = std::filesystem;

std::string formatTime(uint64_t ns) {
  time_t secs = static_cast<time_t>(ns / 1000000000ull);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  char frac[16];
  std::snprintf(frac, sizeof frac, ".%09llu", static_cast<unsigned long long>(ns % 1000000000ull));
  return str(buf, frac, "Z");
}

namespace {

std::string seconds(uint64_t ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f s", static_cast<double>(ns) / 1e9);
  return buf;
}

// Why a file cannot be read, with how much of it is readable (from a front-to-back scan).
Status damaged(const std::string& path, const Status& why) {
  auto src = bag::FileSource::open(path);
  if (!src) return why;
  // Not MCAP at all: recovery cannot help; say what the file looks like instead.
  char head[8] = {};
  const uint64_t n = std::min<uint64_t>((*src)->size(), sizeof head);
  if ((*src)->read(0, n, head).isOk() &&
      (n < bag::kMagicSize || std::memcmp(head, bag::kMagic, 5) != 0)) {
    const std::string_view h(head, n);
    const char* kind =
        h.rfind("\x89PNG", 0) == 0        ? "a PNG image"
        : h.rfind("\xff\xd8\xff", 0) == 0 ? "a JPEG image"
        : h.rfind("#ROSBAG", 0) == 0      ? "a ROS 1 bag (convert it with 'mcap convert')"
        : h.rfind("SQLite", 0) == 0       ? "a ROS 2 SQLite bag (convert it with 'mcap convert')"
        : h.rfind("version https://git-lfs", 0) == 0 ? "a Git LFS pointer (run 'git lfs pull')"
                                                     : nullptr;
    return Status(why.code(), str(path, ": not an MCAP file", kind ? str(" (", kind, ")") : "",
                                  ": give a .mcap recording"));
  }
  bag::StreamOptions so;
  so.expandChunks = true;
  bag::StreamReader reader(**src, so);
  bag::StreamRecord rec;
  uint64_t messages = 0;
  std::string stop;
  for (;;) {
    auto r = reader.next(rec);
    if (!r) {
      stop = r.status().message();
      break;
    }
    if (!*r) break;
    if (std::holds_alternative<bag::Message>(rec.record)) ++messages;
  }
  return Status(
      why.code(),
      str(path, ": ", why.message(), "; readable up to offset ", reader.lastGoodEnd(), " of ",
          (*src)->size(), " bytes (", messages, " messages", stop.empty() ? "" : ", then: ", stop,
          "); 'modelcap bag recover ", path, " OUT.mcap' keeps what is readable"));
}

Result<std::unique_ptr<bag::McapReader>> openReader(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return notFound(str("no such file: ", path));
  auto reader = bag::McapReader::open(path);
  if (!reader) return damaged(path, reader.status());
  return reader;
}

// Decodes messages with the schemas of one file, caching descriptor sets by schema id.
class Decoder {
 public:
  Result<std::unique_ptr<pb::Message>> decode(const bag::MessageView& v) {
    if (!v.schema) return notFound(str("channel ", v.channel->topic, " has no schema"));
    if (v.schema->encoding != "protobuf") {
      return invalidArgument(
          str("schema ", v.schema->name, " is '", v.schema->encoding, "', not protobuf"));
    }
    if (added_.insert(v.schema->id).second) {
      Status s = types_.addDescriptorSet(v.schema->data);
      if (!s.isOk()) return s;
    }
    return types_.decode(v.schema->name, v.message.data.data(), v.message.data.size());
  }

 private:
  DynamicTypes types_;
  std::set<uint16_t> added_;
};

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string jsonLine(const bag::MessageView& v, const std::string& messageJson,
                     const std::string& extra = "") {
  return str("{\"topic\":", jsonString(v.channel->topic), ",\"log_time_ns\":", v.message.logTime,
             ",\"publish_time_ns\":", v.message.publishTime, ",\"sequence\":", v.message.sequence,
             ",\"type\":", jsonString(v.schema ? v.schema->name : ""), extra,
             ",\"message\":", messageJson, "}");
}

std::string sanitise(const std::string& topic) {
  std::string out;
  for (char c : topic) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-') ? c : '_';
  while (!out.empty() && out[0] == '_') out.erase(0, 1);
  return out.empty() ? "topic" : out;
}

}  // namespace

Result<std::string> describeBag(const std::string& path) {
  auto reader = openReader(path);
  if (!reader) return reader.status();
  bag::BagInfo info = (*reader)->info();
  std::string out;
  out += str("path:        ", path, "\n");
  out += str("size:        ", humanBytes(static_cast<double>(info.fileBytes)), " (", info.fileBytes,
             " bytes)\n");
  if (info.indexed) {
    out += "summary:     yes (read from the index)\n";
  } else {
    out +=
        str("summary:     not used (", (*reader)->scanReason(),
            "): read by streaming the whole file; 'modelcap bag recover' writes an indexed copy\n");
  }
  if (!info.library.empty()) out += str("library:     ", info.library, "\n");
  out += str("messages:    ", info.messageCount, "\n");
  if (info.messageCount > 0) {
    out += str("start:       ", formatTime(info.startNs), " (", info.startNs, ")\n");
    out += str("end:         ", formatTime(info.endNs), " (", info.endNs, ")\n");
    out += str("duration:    ", seconds(info.durationNs()), "\n");
  }
  std::vector<std::string> comp;
  for (const auto& [name, n] : info.chunksByCompression)
    comp.push_back(str(name.empty() ? "none" : name, ": ", n));
  out += str("chunks:      ", info.chunkCount, comp.empty() ? "" : str(" (", join(comp, ", "), ")"),
             "\n");
  if (info.uncompressedBytes > 0) {
    out += str("compression: ", humanBytes(static_cast<double>(info.compressedBytes)), " stored / ",
               humanBytes(static_cast<double>(info.uncompressedBytes)), " uncompressed (",
               str(static_cast<int>(100.0 * static_cast<double>(info.compressedBytes) /
                                    static_cast<double>(info.uncompressedBytes))),
               "%)\n");
  }
  if (info.attachmentCount) out += str("attachments: ", info.attachmentCount, "\n");
  if (info.metadataCount) out += str("metadata:    ", info.metadataCount, "\n");
  out += str("topics:      ", info.topics.size(), "\n");
  size_t width = 0;
  for (const auto& t : info.topics) width = std::max(width, t.topic.size());
  for (const auto& t : info.topics) {
    std::string pad(width - t.topic.size(), ' ');
    out += str("  ", t.topic, pad, "  ", t.messageCount, " msgs  [", t.schemaName, "]\n");
  }
  return out;
}

Result<uint64_t> catBag(const std::string& path, const std::set<std::string>& topics, bool json,
                        std::FILE* out) {
  auto reader = openReader(path);
  if (!reader) return reader.status();
  if (!topics.empty()) {
    std::set<std::string> have;
    for (const auto& [id, ch] : (*reader)->channels()) have.insert(ch.topic);
    for (const auto& t : topics)
      if (!have.count(t))
        return notFound(str("the bag has no topic '", t, "' (topics: ",
                            join({have.begin(), have.end()}, ", "), "); see 'modelcap bag info'"));
  }
  bag::ReadFilter filter;
  filter.topics = topics;
  Decoder decoder;
  uint64_t printed = 0;
  Status failure = Status::ok();
  Status s = (*reader)->forEach(filter, [&](const bag::MessageView& v) {
    // A schema this tool cannot decode (none, or not Protobuf: another writer's file) is
    // shown for what it is; a Protobuf message that does not parse is damage, and an error.
    if (!v.schema || v.schema->encoding != "protobuf") {
      const std::string why =
          !v.schema ? "the channel has no schema"
                    : str("schema encoding '", v.schema->encoding, "' (only protobuf is decoded)");
      if (json) {
        std::fprintf(
            out, "%s\n",
            jsonLine(
                v, "null",
                str(",\"undecoded\":{\"message_encoding\":", jsonString(v.channel->messageEncoding),
                    ",\"bytes\":", v.message.data.size(), ",\"reason\":", jsonString(why), "}"))
                .c_str());
      } else {
        std::fprintf(out, "# %s [%s] log %s seq %u\n(not decoded: %s; %zu bytes of %s)\n---\n",
                     v.channel->topic.c_str(), v.schema ? v.schema->name.c_str() : "",
                     formatTime(v.message.logTime).c_str(), v.message.sequence, why.c_str(),
                     v.message.data.size(), v.channel->messageEncoding.c_str());
      }
      ++printed;
      return true;
    }
    auto msg = decoder.decode(v);
    if (!msg) {
      failure = Status(msg.status().code(), str("message ", printed + 1, " on ", v.channel->topic,
                                                ": ", msg.status().message()));
      return false;
    }
    if (json) {
      std::fprintf(out, "%s\n", jsonLine(v, toJson(**msg)).c_str());
    } else {
      std::fprintf(out, "# %s [%s] log %s seq %u\n%s---\n", v.channel->topic.c_str(),
                   v.schema->name.c_str(), formatTime(v.message.logTime).c_str(),
                   v.message.sequence, toText(**msg).c_str());
    }
    ++printed;
    return true;
  });
  if (!s.isOk()) return damaged(path, s);
  if (!failure.isOk()) return failure;
  return printed;
}

bool looksLikeImage(const pb::Descriptor* d) {
  using F = pb::FieldDescriptor;
  auto isInt = [](const F* f) {
    return f && !f->is_repeated() &&
           (f->cpp_type() == F::CPPTYPE_UINT32 || f->cpp_type() == F::CPPTYPE_INT32 ||
            f->cpp_type() == F::CPPTYPE_UINT64 || f->cpp_type() == F::CPPTYPE_INT64);
  };
  const F* enc = d->FindFieldByName("encoding");
  const F* data = d->FindFieldByName("data");
  return isInt(d->FindFieldByName("width")) && isInt(d->FindFieldByName("height")) && enc &&
         !enc->is_repeated() && enc->type() == F::TYPE_STRING && data && !data->is_repeated() &&
         data->type() == F::TYPE_BYTES;
}

namespace {
int64_t intField(const pb::Message& m, const char* name) {
  const pb::FieldDescriptor* f = m.GetDescriptor()->FindFieldByName(name);
  if (!f || f->is_repeated()) return 0;
  const pb::Reflection* r = m.GetReflection();
  switch (f->cpp_type()) {
    case pb::FieldDescriptor::CPPTYPE_UINT32:
      return r->GetUInt32(m, f);
    case pb::FieldDescriptor::CPPTYPE_INT32:
      return r->GetInt32(m, f);
    case pb::FieldDescriptor::CPPTYPE_UINT64:
      return static_cast<int64_t>(r->GetUInt64(m, f));
    case pb::FieldDescriptor::CPPTYPE_INT64:
      return r->GetInt64(m, f);
    default:
      return 0;
  }
}
}  // namespace

Status writeImagePng(const pb::Message& image, const std::string& path) {
  if (!looksLikeImage(image.GetDescriptor()))
    return invalidArgument(str(image.GetTypeName(), " is not image-like"));
  const pb::Reflection* r = image.GetReflection();
  const pb::Descriptor* d = image.GetDescriptor();
  const int64_t w = intField(image, "width"), h = intField(image, "height");
  const std::string enc = r->GetString(image, d->FindFieldByName("encoding"));
  std::string scratch;
  const std::string& data = r->GetStringReference(image, d->FindFieldByName("data"), &scratch);
  int channels = 0, depth = CV_8U;
  bool swapRB = false;
  if (enc == "mono8" || enc == "8UC1")
    channels = 1;
  else if (enc == "mono16" || enc == "16UC1")
    channels = 1, depth = CV_16U;
  else if (enc == "bgr8" || enc == "8UC3")
    channels = 3;
  else if (enc == "rgb8")
    channels = 3, swapRB = true;
  else if (enc == "bgra8" || enc == "8UC4")
    channels = 4;
  else if (enc == "rgba8")
    channels = 4, swapRB = true;
  else
    return invalidArgument(str("image encoding '", enc,
                               "' is not supported (mono8, mono16, rgb8, bgr8, rgba8, bgra8)"));
  if (w <= 0 || h <= 0 || w > 65535 || h > 65535)
    return invalidArgument(str("image size ", w, "x", h, " is not valid"));
  const size_t pixel = static_cast<size_t>(channels) * (depth == CV_16U ? 2 : 1);
  size_t step = static_cast<size_t>(intField(image, "step"));
  if (step == 0) step = static_cast<size_t>(w) * pixel;
  if (step < static_cast<size_t>(w) * pixel || data.size() < step * static_cast<size_t>(h))
    return invalidArgument(str("image data holds ", data.size(), " bytes, ", w, "x", h, " ", enc,
                               " needs ", step * static_cast<size_t>(h)));
  cv::Mat view(static_cast<int>(h), static_cast<int>(w), CV_MAKETYPE(depth, channels),
               const_cast<char*>(data.data()), step);
  cv::Mat img = view.clone();
  if (swapRB) {
    for (int y = 0; y < img.rows; ++y) {
      uint8_t* row = img.ptr<uint8_t>(y);
      for (int x = 0; x < img.cols; ++x) std::swap(row[x * channels], row[x * channels + 2]);
    }
  }
  try {
    if (!cv::imwrite(path, img)) return internalError(str("could not write ", path));
  } catch (const cv::Exception& e) {
    return internalError(str("could not write ", path, ": ", e.what()));
  }
  return Status::ok();
}

Result<ExportResult> exportTopic(const std::string& path, const std::string& topic,
                                 const std::string& outDir) {
  auto reader = openReader(path);
  if (!reader) return reader.status();
  bool have = false;
  std::vector<std::string> names;
  for (const auto& [id, ch] : (*reader)->channels()) {
    have = have || ch.topic == topic;
    names.push_back(ch.topic);
  }
  if (!have)
    return notFound(str("the bag has no topic '", topic, "' (topics: ", join(names, ", "),
                        "); see 'modelcap bag info'"));
  std::error_code ec;
  fs::create_directories(outDir, ec);
  if (ec) return internalError(str("cannot create ", outDir, ": ", ec.message()));
  ExportResult res;
  const std::string base = sanitise(topic);
  res.jsonlPath = (fs::path(outDir) / (base + ".jsonl")).string();
  std::ofstream jsonl(res.jsonlPath);
  if (!jsonl) return internalError(str("cannot write ", res.jsonlPath));
  bag::ReadFilter filter;
  filter.topics = {topic};
  Decoder decoder;
  Status failure = Status::ok();
  Status s = (*reader)->forEach(filter, [&](const bag::MessageView& v) {
    auto msg = decoder.decode(v);
    if (!msg) {
      failure = Status(msg.status().code(),
                       str("message ", res.messages + 1, ": ", msg.status().message()));
      return false;
    }
    std::string extra;
    if (looksLikeImage((*msg)->GetDescriptor())) {
      char name[64];
      std::snprintf(name, sizeof name, "_%06llu.png",
                    static_cast<unsigned long long>(res.messages));
      std::string file = base + name;
      Status w = writeImagePng(**msg, (fs::path(outDir) / file).string());
      if (!w.isOk()) {
        failure = Status(w.code(), str("message ", res.messages + 1, ": ", w.message()));
        return false;
      }
      ++res.images;
      extra = str(",\"image\":", jsonString(file));
      (*msg)->GetReflection()->ClearField(msg->get(),
                                          (*msg)->GetDescriptor()->FindFieldByName("data"));
    }
    jsonl << jsonLine(v, toJson(**msg), extra) << "\n";
    ++res.messages;
    return true;
  });
  if (!s.isOk()) return damaged(path, s);
  if (!failure.isOk()) return failure;
  jsonl.close();
  if (!jsonl) return internalError(str("writing ", res.jsonlPath, " failed"));
  return res;
}

Result<std::string> recoverBag(const std::string& in, const std::string& out,
                               bag::Compression compression) {
  std::error_code ec;
  if (!fs::exists(in, ec)) return notFound(str("no such file: ", in));
  if (fs::equivalent(in, out, ec)) return invalidArgument("IN and OUT must be different files");
  bag::RecoverOptions opt;
  opt.writer.compression = compression;
  opt.writer.library = "modelcap bag recover";
  auto r = bag::recover(in, out, opt);
  if (!r) return r.status();
  std::string s;
  s += str("input:    ", in, " (", r->inputBytes, " bytes, ", r->goodBytes, " readable",
           r->complete ? ", complete, every check passed" : "", ")\n");
  if (!r->complete)
    s += str("stopped:  ",
             r->stopReason.empty() ? "at the end, with damage on the way (see the notes)"
                                   : r->stopReason,
             "\n");
  s +=
      str("kept:     ", r->chunksKept, " chunks, ", r->looseMessages, " messages outside chunks\n");
  s += str("dropped:  ", r->chunksDropped, " damaged chunks, ", r->messagesDropped,
           " messages on undefined channels, ", r->inputBytes - r->goodBytes,
           " bytes after the last readable record\n");
  if (r->untrustedDropped || r->fromSummary)
    s += str("checked:  ", r->fromSummary,
             " schemas/channels taken from the summary's intact copy, ", r->untrustedDropped,
             " untrusted records dropped\n");
  for (const auto& n : r->notes) s += str("note:     ", n, "\n");
  s += str("output:   ", out, ": ", r->written.messages, " messages, ", r->written.channels,
           " channels, ", r->written.chunks, " chunks, ", r->written.bytes, " bytes\n");
  return s;
}

Result<VerifyReport> verifyBag(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return notFound(str("no such file: ", path));
  auto src = bag::FileSource::open(path);
  if (!src) return src.status();
  VerifyReport rep;
  {
    char head[8] = {};
    const uint64_t n = std::min<uint64_t>((*src)->size(), sizeof head);
    if (!(*src)->read(0, n, head).isOk() || n < bag::kMagicSize ||
        std::memcmp(head, bag::kMagic, bag::kMagicSize) != 0)
      return damaged(path, dataLoss("bad magic at offset 0: not an MCAP file"));
  }
  bag::StreamReader reader(**src);
  bag::StreamRecord sr;
  std::map<uint16_t, bag::Schema> schemas;
  std::map<uint16_t, bag::Channel> channels;
  std::map<uint16_t, uint64_t> perChannel;
  std::optional<bag::Statistics> stats;
  std::vector<bag::ChunkIndex> chunkIndexes;
  bool afterDataEnd = false, ended = false;
  DynamicTypes types;
  std::set<uint16_t> added;
  std::map<uint16_t, uint64_t> decodeFailures;  // per channel
  bool footerSeen = false;                      // a footer that failed a check is still there
  for (;;) {
    auto r = reader.next(sr);
    if (!r) {
      rep.problems.push_back(r.status().message());
      if (r.status().message().find("Footer record") != std::string::npos ||
          r.status().message().find("closing magic") != std::string::npos)
        footerSeen = true;
      if (r.status().message().find("data section CRC mismatch") != std::string::npos)
        afterDataEnd = true;  // that Data End is not yielded: what follows is the summary
      if (reader.canContinue()) continue;
      break;
    }
    if (!*r) {
      ended = true;
      break;
    }
    ++rep.records;
    std::visit(
        [&](auto& rec) {
          using T = std::decay_t<decltype(rec)>;
          if constexpr (std::is_same_v<T, bag::Schema>) {
            if (!afterDataEnd) schemas[rec.id] = rec;
          } else if constexpr (std::is_same_v<T, bag::Channel>) {
            if (!afterDataEnd) channels[rec.id] = rec;
          } else if constexpr (std::is_same_v<T, bag::Chunk>) {
            ++rep.chunks;
          } else if constexpr (std::is_same_v<T, bag::DataEnd>) {
            afterDataEnd = true;
          } else if constexpr (std::is_same_v<T, bag::Statistics>) {
            stats = rec;
          } else if constexpr (std::is_same_v<T, bag::ChunkIndex>) {
            chunkIndexes.push_back(rec);
          } else if constexpr (std::is_same_v<T, bag::Message>) {
            ++rep.messages;
            ++perChannel[rec.channelId];
            auto ch = channels.find(rec.channelId);
            if (ch == channels.end()) {
              rep.problems.push_back(str("offset ", sr.offset, ": a message on channel ",
                                         rec.channelId, ", defined by no Channel before it"));
              return;
            }
            auto sc = schemas.find(ch->second.schemaId);
            if (sc == schemas.end() || sc->second.encoding != "protobuf") {
              ++rep.undecodable;
              return;
            }
            if (added.insert(sc->first).second) {
              Status st = types.addDescriptorSet(sc->second.data);
              if (!st.isOk())
                rep.problems.push_back(str("schema ", sc->first, " '", sc->second.name,
                                           "': its descriptor set does not load: ", st.message()));
            }
            auto m = types.decode(sc->second.name, rec.data.data(), rec.data.size());
            if (m) {
              ++rep.decoded;
            } else if (decodeFailures[rec.channelId]++ == 0) {  // the first per channel
              rep.problems.push_back(str("offset ", sr.offset, ": a message on ", ch->second.topic,
                                         " (seq ", rec.sequence, ") does not decode as ",
                                         sc->second.name, ": ", m.status().message()));
            }
          }
        },
        sr.record);
    if (rep.problems.size() > 1000) {
      rep.problems.push_back("more than 1000 problems: stopped");
      break;
    }
  }
  for (const auto& [id, n] : decodeFailures)
    if (n > 1)
      rep.problems.push_back(str(n - 1, " more messages on channel ", id, " do not decode"));
  // The summary against the data.
  if (stats) {
    if (stats->messageCount != rep.messages)
      rep.problems.push_back(str("the summary's Statistics count ", stats->messageCount,
                                 " messages; the data holds ", rep.messages));
    for (const auto& [id, n] : stats->channelMessageCounts)
      if (perChannel[id] != n)
        rep.problems.push_back(str("the summary counts ", n, " messages on channel ", id,
                                   "; the data holds ", perChannel[id]));
  }
  if (!chunkIndexes.empty() && chunkIndexes.size() != rep.chunks)
    rep.problems.push_back(
        str("the summary indexes ", chunkIndexes.size(), " chunks; the data holds ", rep.chunks));
  rep.text =
      str("path:        ", path, "\n", "records:     ", rep.records, " (", rep.chunks, " chunks)\n",
          "messages:    ", rep.messages, ": ", rep.decoded, " decoded with their Protobuf schema, ",
          rep.undecodable, " with another encoding (not decoded)\n",
          "CRCs:        every chunk, data section, "
          "summary and attachment CRC the file carries\n",
          "summary:     ",
          !afterDataEnd ? "none (no Data End)"
          : stats       ? "checked against the data"
                        : "no Statistics",
          "\n", "end:         ",
          ended        ? "footer and closing magic"
          : footerSeen ? "a footer that failed its checks"
                       : "cut short",
          "\n");
  if (!ended && !footerSeen &&
      std::find_if(rep.problems.begin(), rep.problems.end(), [](const std::string& p) {
        return p.find("truncated") != std::string::npos;
      }) == rep.problems.end())
    rep.problems.push_back("the file ends without its footer");
  for (const auto& p : rep.problems) rep.text += str("problem:     ", p, "\n");
  rep.text += rep.problems.empty()
                  ? "verdict:     sound\n"
                  : str("verdict:     ", rep.problems.size(),
                        " problem(s); 'modelcap bag recover' keeps what is sound\n");
  return rep;
}

Result<uint64_t> exportFoxglove(const std::string& in, const std::string& out) {
  auto reader = openReader(in);
  if (!reader) return reader.status();
  std::error_code ec;
  if (fs::exists(out, ec) && fs::equivalent(in, out, ec)) {
    return invalidArgument(str("--out ", out, " is the input: give another file"));
  }
  RecordOptions ro;
  ro.path = out;
  auto rec = BagRecorder::open(ro);
  if (!rec) return Status(rec.status().code(), str("cannot write ", out, ": ", rec.status().message()));
  uint64_t before = 0, foreign = 0;
  Status failure = Status::ok();
  Status s = (*reader)->forEach(bag::ReadFilter{}, [&](const bag::MessageView& v) {
    if (!v.schema || v.schema->encoding != "protobuf" || v.channel->messageEncoding != "protobuf") {
      ++foreign;  // another writer's JSON or ROS channel: this export carries Protobuf only
      return true;
    }
    IncomingMessage m;
    m.topic = v.channel->topic;
    m.type = v.schema->name;
    m.descriptorSet = v.schema->data;
    m.seq = v.message.sequence;
    m.publishTimeNs = static_cast<int64_t>(v.message.publishTime);
    m.receiveTimeNs = static_cast<int64_t>(v.message.logTime);
    m.data = reinterpret_cast<const uint8_t*>(v.message.data.data());
    m.size = v.message.data.size();
    ++before;
    failure = writeWithFoxglove(**rec, m, true);
    return failure.isOk();
  });
  Status closed = (*rec)->close();
  if (!s.isOk()) return s;
  if (!failure.isOk()) return failure;
  if (!closed.isOk()) return closed;
  if (foreign > 0) {
    std::fprintf(stderr, "modelcap: %llu messages of channels without a Protobuf schema were left out\n",
                 static_cast<unsigned long long>(foreign));
  }
  return (*rec)->totalMessages() - before;
}

}  // namespace modelcap::bagtools
