#include "modelcap/bag/recover.hpp"

#include <map>

#include "modelcap/bag/reader.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::bag {

namespace {
const std::string& nameOf(const Schema& s) {
  return s.name;
}
const std::string& nameOf(const Channel& c) {
  return c.topic;
}
}  // namespace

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
  // First pass: did the data section pass its CRC, and the summary's copies of the schemas
  // and channels (when the summary passes the footer's CRC).
  bool dataSectionDamaged = false, summaryIntact = false;
  std::map<uint16_t, Schema> summarySchemas;
  std::map<uint16_t, Channel> summaryChannels;
  {
    StreamOptions so;
    so.expandChunks = false;
    StreamReader scan(in, so);
    StreamRecord rec;
    bool afterEnd = false;
    for (;;) {
      auto r = scan.next(rec);
      if (!r) {
        const std::string& m = r.status().message();
        const bool dataEndFailed = m.find("data section CRC mismatch") != std::string::npos;
        // Anything skipped outside a chunk (a chunk has its own CRC) leaves the data section's
        // own check failed or unmade: its loose records cannot be trusted.
        // (A file that is cut short is not damaged before the cut: only skipped records count.)
        if (dataEndFailed ||
            (scan.canContinue() && !afterEnd && m.find("Chunk record") == std::string::npos))
          dataSectionDamaged = true;
        if (dataEndFailed) afterEnd = true;
        if (scan.canContinue()) continue;
        break;
      }
      if (!*r) {
        summaryIntact = afterEnd;
        break;
      }
      if (std::holds_alternative<DataEnd>(rec.record)) afterEnd = true;
      if (!afterEnd) continue;
      if (auto* sc = std::get_if<Schema>(&rec.record)) summarySchemas[sc->id] = *sc;
      if (auto* ch = std::get_if<Channel>(&rec.record)) summaryChannels[ch->id] = *ch;
    }
    if (!summaryIntact) {
      summarySchemas.clear();
      summaryChannels.clear();
    }
    if (dataSectionDamaged) {
      result.notes.push_back(
          "the data section fails its CRC (Data End): records outside chunks cannot be "
          "trusted");
    }
  }
  auto untrusted = [&](const StreamRecord& r) { return dataSectionDamaged && !r.inChunk; };
  // The copy of a schema or channel to write: the summary's intact one when it has one (noted
  // when the data section's differs), else the data section's own, or none (dropped, noted)
  // when that cannot be trusted.
  auto trustedCopy = [&](const auto& rec, const auto& summary, const StreamRecord& where,
                         const char* kind) -> const std::decay_t<decltype(rec)>* {
    if (auto it = summary.find(rec.id); it != summary.end()) {
      if (!(it->second == rec)) {
        result.notes.push_back(str(kind, " ", rec.id, " '", nameOf(it->second),
                                   "': the data section's copy differs from the summary's "
                                   "intact one, which was kept"));
        ++result.fromSummary;
      }
      return &it->second;
    }
    if (untrusted(where)) {
      result.notes.push_back(str(kind, " ", rec.id, " '", nameOf(rec),
                                 "' dropped: outside chunks in a damaged data section, no copy "
                                 "in the summary"));
      ++result.untrustedDropped;
      return nullptr;
    }
    return &rec;
  };

  std::map<uint16_t, uint16_t> schemaIds;  // input id -> output id
  std::map<uint16_t, uint16_t> channelIds;
  // A channel (and its schema) the data section lost but the summary holds intact: taken from
  // the summary, so its messages (checked by their chunk's CRC) are kept.
  auto adoptFromSummary = [&](uint16_t channelId) {
    auto ch = summaryChannels.find(channelId);
    if (ch == summaryChannels.end() || !writer) return;
    uint16_t schema = 0;
    if (ch->second.schemaId != 0) {
      auto known = schemaIds.find(ch->second.schemaId);
      if (known == schemaIds.end()) {
        auto sc = summarySchemas.find(ch->second.schemaId);
        if (sc == summarySchemas.end()) return;
        auto id = writer->addSchema(sc->second.name, sc->second.encoding, sc->second.data);
        if (!id) return;
        known = schemaIds.emplace(sc->first, *id).first;
      }
      schema = known->second;
    }
    auto id = writer->addChannel(ch->second.topic, schema, ch->second.messageEncoding,
                                 ch->second.metadata);
    if (!id) return;
    channelIds[channelId] = *id;
    ++result.fromSummary;
    result.notes.push_back(str("channel ", channelId, " '", ch->second.topic,
                               "': no readable copy in the data section; the summary's was used"));
  };
  uint64_t untrustedMessages = 0;
  bool dataEnded = false, skippedDamage = false;
  for (;;) {
    auto r = reader.next(sr);
    if (!r) {
      if (reader.position() <= kMagicSize && !writer && reader.lastGoodEnd() == 0) {
        return r.status();  // not MCAP at all
      }
      if (reader.canContinue()) {
        skippedDamage = true;
        if (r.status().message().find("Chunk record") != std::string::npos && !sr.inChunk) {
          ++result.chunksDropped;
          result.notes.push_back(str("a chunk dropped: ", r.status().message()));
        }
        // The Data End whose CRC failed: what follows is the summary.
        if (r.status().message().find("data section CRC mismatch") != std::string::npos)
          dataEnded = true;
        continue;
      }
      result.stopReason = r.status().message();
      break;
    }
    if (!*r) {
      result.complete = !dataSectionDamaged && !skippedDamage && result.chunksDropped == 0;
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
              const Schema* use = trustedCopy(rec, summarySchemas, sr, "schema");
              if (!use) return;
              auto id = writer->addSchema(use->name, use->encoding, use->data);
              if (!id) {
                s = id.status();
                return;
              }
              schemaIds[rec.id] = *id;
            } else if constexpr (std::is_same_v<T, Channel>) {
              if (channelIds.count(rec.id)) return;
              const Channel* use = trustedCopy(rec, summaryChannels, sr, "channel");
              if (!use) return;
              uint16_t schema = 0;
              if (use->schemaId != 0) {
                auto it = schemaIds.find(use->schemaId);
                if (it == schemaIds.end()) {  // schema never seen (or dropped): unusable
                  result.notes.push_back(str("channel ", rec.id, " '", use->topic,
                                             "' dropped: its schema ", use->schemaId,
                                             " is not available"));
                  ++result.untrustedDropped;
                  return;
                }
                schema = it->second;
              }
              auto id = writer->addChannel(use->topic, schema, use->messageEncoding, use->metadata);
              if (id) channelIds[rec.id] = *id;
            } else if constexpr (std::is_same_v<T, Message>) {
              if (untrusted(sr)) {
                ++result.untrustedDropped;
                ++untrustedMessages;
                return;
              }
              if (!channelIds.count(rec.channelId)) adoptFromSummary(rec.channelId);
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
              if (untrusted(sr) && rec.crc == 0) {  // its own CRC, when it has one, passed
                ++result.untrustedDropped;
                result.notes.push_back(str("attachment '", rec.name,
                                           "' dropped: no CRC of its "
                                           "own in a damaged data section"));
                return;
              }
              s = writer->addAttachment(rec);
            } else if constexpr (std::is_same_v<T, Metadata>) {
              if (untrusted(sr)) {
                ++result.untrustedDropped;
                result.notes.push_back(
                    str("metadata '", rec.name, "' dropped: in a damaged data section"));
                return;
              }
              s = writer->addMetadata(rec);
            } else if constexpr (std::is_same_v<T, DataEnd>) {
              dataEnded = true;
            }
          }
        },
        sr.record);
    if (!s.isOk()) return s;
  }
  if (untrustedMessages)
    result.notes.push_back(
        str(untrustedMessages, " messages outside chunks dropped: in a damaged data section"));
  result.goodBytes = reader.lastGoodEnd();
  MC_RETURN_IF_ERROR(ensureWriter(Header{}));
  MC_RETURN_IF_ERROR(writer->close());
  result.written = writer->summary();
  return result;
}

}  // namespace modelcap::bag
