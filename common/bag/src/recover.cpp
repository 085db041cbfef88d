#include "modelcap/bag/recover.hpp"

#include <map>

#include "modelcap/bag/reader.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::bag {

Result<RecoverResult> recover(const std::string& inPath, const std::string& outPath,
                              const RecoverOptions& options) {
  if (inPath == outPath) return invalidArgument("recover: input and output must differ");
  auto in = FileSource::open(inPath);
  if (!in) return in.status();
  auto out = FileSink::open(outPath);
  if (!out) return out.status();
  return recover(*in.value(), std::move(out).value(), options);
}

Result<RecoverResult> recover(const ByteSource& in, std::unique_ptr<ByteSink> out,
                              const RecoverOptions& options) {
  RecoverResult result;
  result.inputBytes = in.size();
  WriterOptions wo = options.writer;
  wo.splitBytes = 0;
  StreamReader reader(in);
  StreamRecord sr;
  std::unique_ptr<McapWriter> writer;
  auto ensureWriter = [&](const Header& h) -> Status {
    if (writer) return Status::ok();
    if (wo.profile.empty()) wo.profile = h.profile;
    auto w = McapWriter::open(std::move(out), wo);
    if (!w) return w.status();
    writer = std::move(w).value();
    return Status::ok();
  };
  std::map<uint16_t, uint16_t> schemaIds;   // input id -> output id
  std::map<uint16_t, uint16_t> channelIds;
  bool dataEnded = false;
  for (;;) {
    auto r = reader.next(sr);
    if (!r) {
      if (reader.position() <= kMagicSize && !writer && reader.lastGoodEnd() == 0) {
        return r.status();  // not MCAP at all
      }
      if (reader.canContinue()) {
        if (r.status().message().find("Chunk record") != std::string::npos && !sr.inChunk) {
          ++result.chunksDropped;
        }
        continue;
      }
      result.stopReason = r.status().message();
      break;
    }
    if (!*r) {
      result.complete = true;
      break;
    }
    if (dataEnded) continue;
    Status s = Status::ok();
    std::visit(
        [&](auto& rec) {
          using T = std::decay_t<decltype(rec)>;
          if constexpr (std::is_same_v<T, Header>) {
            s = ensureWriter(rec);
          } else {
            s = ensureWriter(Header{});
            if (!s.isOk()) return;
            if constexpr (std::is_same_v<T, Schema>) {
              if (rec.id == 0 || schemaIds.count(rec.id)) return;
              auto id = writer->addSchema(rec.name, rec.encoding, rec.data);
              if (!id) {
                s = id.status();
                return;
              }
              schemaIds[rec.id] = *id;
            } else if constexpr (std::is_same_v<T, Channel>) {
              if (channelIds.count(rec.id)) return;
              uint16_t schema = 0;
              if (rec.schemaId != 0) {
                auto it = schemaIds.find(rec.schemaId);
                if (it == schemaIds.end()) return;  // schema never seen: channel unusable
                schema = it->second;
              }
              auto id = writer->addChannel(rec.topic, schema, rec.messageEncoding, rec.metadata);
              if (id) channelIds[rec.id] = *id;
            } else if constexpr (std::is_same_v<T, Message>) {
              auto it = channelIds.find(rec.channelId);
              if (it == channelIds.end()) {
                ++result.messagesDropped;
                return;
              }
              if (!sr.inChunk) ++result.looseMessages;
              s = writer->write(it->second, rec.sequence, rec.logTime, rec.publishTime, rec.data);
            } else if constexpr (std::is_same_v<T, Chunk>) {
              ++result.chunksKept;
            } else if constexpr (std::is_same_v<T, Attachment>) {
              s = writer->addAttachment(rec);
            } else if constexpr (std::is_same_v<T, Metadata>) {
              s = writer->addMetadata(rec);
            } else if constexpr (std::is_same_v<T, DataEnd>) {
              dataEnded = true;
            }
          }
        },
        sr.record);
    if (!s.isOk()) return s;
  }
  result.goodBytes = reader.lastGoodEnd();
  MC_RETURN_IF_ERROR(ensureWriter(Header{}));
  MC_RETURN_IF_ERROR(writer->close());
  result.written = writer->summary();
  return result;
}

}  // namespace modelcap::bag
