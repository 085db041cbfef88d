#include <algorithm>
#include <map>
#include <google/protobuf/util/field_comparator.h>
#include <google/protobuf/text_format.h>
#include <google/protobuf/util/message_differencer.h>

#include "modelcap/bag/reader.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/dynamic.hpp"
#include "modelcap/replay/replay.hpp"

namespace modelcap::replay {
namespace {

namespace pb = google::protobuf;

struct Item {
  std::string topic;
  std::string type;
  std::string descriptorSet;
  uint64_t logTime = 0, publishTime = 0;
  std::string data;
};

Result<std::vector<Item>> readAll(const std::string& path) {
  auto reader = bag::McapReader::open(path);
  if (!reader) return Status(reader.status().code(), str(path, ": ", reader.status().message()));
  auto cursor = (*reader)->messages();
  if (!cursor) return cursor.status();
  std::vector<Item> out;
  bag::MessageView v;
  while (true) {
    auto more = (*cursor)->next(v);
    if (!more) return Status(more.status().code(), str(path, ": ", more.status().message()));
    if (!*more) break;
    Item it;
    it.topic = v.channel ? v.channel->topic : "?";
    if (v.schema) {
      it.type = v.schema->name;
      it.descriptorSet = v.schema->data;
    }
    it.logTime = v.message.logTime;
    it.publishTime = v.message.publishTime;
    it.data = std::move(v.message.data);
    out.push_back(std::move(it));
  }
  return out;
}

// Collects the first difference the differencer reports, by field path.
class FirstDifference : public pb::util::MessageDifferencer::Reporter {
 public:
  std::string text;
  void ReportAdded(const pb::Message&, const pb::Message& m2,
                   const std::vector<pb::util::MessageDifferencer::SpecificField>& path) override {
    set(path, "(absent)", valueAt(m2, path));
  }
  void ReportDeleted(const pb::Message& m1, const pb::Message&,
                     const std::vector<pb::util::MessageDifferencer::SpecificField>& path) override {
    set(path, valueAt(m1, path), "(absent)");
  }
  void ReportModified(const pb::Message& m1, const pb::Message& m2,
                      const std::vector<pb::util::MessageDifferencer::SpecificField>& path) override {
    set(path, valueAt(m1, path), valueAt(m2, path));
  }

 private:
  static std::string pathText(const std::vector<pb::util::MessageDifferencer::SpecificField>& path) {
    std::string s;
    for (const auto& f : path) {
      if (!s.empty()) s += ".";
      s += f.field ? f.field->name() : "?";
      if (f.index >= 0) s += str("[", f.index, "]");
    }
    return s;
  }
  static std::string valueAt(const pb::Message& root,
                             const std::vector<pb::util::MessageDifferencer::SpecificField>& path) {
    // The differencer hands over the innermost messages it compares (an element of a
    // repeated field, say), not always the top-level ones: walk the path from the deepest
    // element that belongs to `root`'s type.
    size_t from = 0;
    for (size_t i = path.size(); i-- > 0;) {
      if (path[i].field && path[i].field->containing_type() == root.GetDescriptor()) {
        from = i;
        break;
      }
    }
    const pb::Message* m = &root;
    for (size_t i = from; i + 1 < path.size(); ++i) {
      const auto& f = path[i];
      const pb::Reflection* r = m->GetReflection();
      m = f.field->is_repeated() ? &r->GetRepeatedMessage(*m, f.field, f.index)
                                 : &r->GetMessage(*m, f.field);
    }
    const auto& last = path.back();
    std::string out;
    if (last.field->is_repeated()) {
      if (last.index < 0) return "?";
      pb::TextFormat::PrintFieldValueToString(*m, last.field, last.index, &out);
    } else {
      pb::TextFormat::PrintFieldValueToString(*m, last.field, -1, &out);
    }
    if (out.size() > 120) out = out.substr(0, 117) + "...";
    return out;
  }
  void set(const std::vector<pb::util::MessageDifferencer::SpecificField>& path,
           const std::string& a, const std::string& b) {
    if (!text.empty()) return;
    text = str("field ", pathText(path), ": expected ", a, ", got ", b);
  }
};

bool ignored(const DiffOptions& o, const std::string& type, const std::string& path) {
  for (const auto& f : o.ignoreFields) {
    auto colon = f.find(':');
    if (colon == std::string::npos ? f == path : (f.substr(0, colon) == type && f.substr(colon + 1) == path))
      return true;
  }
  return false;
}

// Clears ignored fields (by dotted path) in place.
void clearIgnored(pb::Message& m, const DiffOptions& o, const std::string& type,
                  const std::string& prefix = "") {
  const pb::Reflection* r = m.GetReflection();
  std::vector<const pb::FieldDescriptor*> fields;
  r->ListFields(m, &fields);
  for (const auto* f : fields) {
    std::string path = prefix.empty() ? f->name() : prefix + "." + f->name();
    if (ignored(o, type, path)) {
      r->ClearField(&m, f);
    } else if (f->type() == pb::FieldDescriptor::TYPE_MESSAGE) {
      if (f->is_repeated()) {
        for (int i = 0; i < r->FieldSize(m, f); ++i)
          clearIgnored(*r->MutableRepeatedMessage(&m, f, i), o, type, path);
      } else {
        clearIgnored(*r->MutableMessage(&m, f), o, type, path);
      }
    }
  }
}

}  // namespace

Result<std::optional<std::string>> diffBags(const std::string& expected, const std::string& actual,
                                           const DiffOptions& options) {
  auto a = readAll(expected);
  if (!a) return a.status();
  auto b = readAll(actual);
  if (!b) return b.status();
  // Per topic, in recorded order: a lock-step step that publishes on several topics hands
  // them to the recorder in arrival order, which the graph does not fix across publishers;
  // within one topic the order is the publisher's.
  auto byTopic = [](const Item& l, const Item& r) { return l.topic < r.topic; };
  std::stable_sort(a->begin(), a->end(), byTopic);
  std::stable_sort(b->begin(), b->end(), byTopic);
  std::map<std::string, std::pair<size_t, size_t>> counts;
  for (const Item& x : *a) ++counts[x.topic].first;
  for (const Item& y : *b) ++counts[y.topic].second;
  for (const auto& [topic, c] : counts) {
    if (c.first != c.second) {
      return std::optional<std::string>(str("topic ", topic, ": expected ", c.first,
                                            " messages, got ", c.second));
    }
  }
  DynamicTypes types;
  std::map<std::string, uint64_t> indexOnTopic;
  const size_t n = std::min(a->size(), b->size());
  for (size_t i = 0; i < n; ++i) {
    const Item& x = (*a)[i];
    const Item& y = (*b)[i];
    const uint64_t k = indexOnTopic[x.topic]++;
    const std::string where = str("message ", i, " (", x.topic, " #", k, ")");
    if (x.topic != y.topic) {
      return std::optional<std::string>(
          str(where, ": expected topic ", x.topic, ", got ", y.topic));
    }
    if (x.type != y.type) {
      return std::optional<std::string>(str(where, ": expected type ", x.type, ", got ", y.type));
    }
    if (options.compareTimes && x.logTime != y.logTime) {
      return std::optional<std::string>(
          str(where, ": log time expected ", x.logTime, " ns, got ", y.logTime, " ns"));
    }
    if (options.compareTimes && x.publishTime != y.publishTime) {
      return std::optional<std::string>(
          str(where, ": publish time expected ", x.publishTime, " ns, got ", y.publishTime, " ns"));
    }
    if (x.data == y.data && options.ignoreFields.empty()) continue;
    (void)types.addDescriptorSet(x.descriptorSet);
    auto mx = types.decode(x.type, x.data.data(), x.data.size());
    auto my = types.decode(y.type, y.data.data(), y.data.size());
    if (!mx || !my) {
      if (x.data != y.data) {
        return std::optional<std::string>(
            str(where, ": payloads differ (", x.data.size(), " vs ", y.data.size(),
                " bytes) and could not be decoded to say where"));
      }
      continue;
    }
    clearIgnored(**mx, options, x.type);
    clearIgnored(**my, options, y.type);
    pb::util::MessageDifferencer differ;
    FirstDifference report;
    differ.ReportDifferencesTo(&report);
    if (!differ.Compare(**mx, **my)) {
      return std::optional<std::string>(str(where, " [", x.type, "]: ",
                                            report.text.empty() ? "payloads differ" : report.text));
    }
  }
  if (a->size() != b->size()) {
    const auto& longer = a->size() > b->size() ? *a : *b;
    return std::optional<std::string>(
        str("expected ", a->size(), " messages, got ", b->size(), "; first unmatched: message ",
            n, " on ", longer[n].topic));
  }
  return std::optional<std::string>();
}

}  // namespace modelcap::replay
