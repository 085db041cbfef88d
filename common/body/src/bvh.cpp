#include "modelcap/body/bvh.hpp"

#include <cmath>
#include <functional>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {
namespace {

constexpr int kMaxDepth = 512;

struct Token {
  std::string text;
  int line;
};

// Splits into whitespace-separated tokens, with '{' and '}' always on their own.
std::vector<Token> tokenizeLine(std::string_view line, int lineNo) {
  std::vector<Token> out;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) out.push_back({cur, lineNo});
    cur.clear();
  };
  for (char c : line) {
    if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
      flush();
    } else if (c == '{' || c == '}') {
      flush();
      out.push_back({std::string(1, c), lineNo});
    } else {
      cur.push_back(c);
    }
  }
  flush();
  return out;
}

std::optional<BvhChannel> channelFromString(std::string_view s) {
  const std::string l = [&] {
    std::string r(s);
    for (auto& ch : r) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    return r;
  }();
  if (l == "xposition") return BvhChannel::kXposition;
  if (l == "yposition") return BvhChannel::kYposition;
  if (l == "zposition") return BvhChannel::kZposition;
  if (l == "xrotation") return BvhChannel::kXrotation;
  if (l == "yrotation") return BvhChannel::kYrotation;
  if (l == "zrotation") return BvhChannel::kZrotation;
  return std::nullopt;
}

class Parser {
 public:
  explicit Parser(std::string_view text) {
    int lineNo = 0;
    size_t pos = 0;
    while (pos <= text.size()) {
      size_t end = text.find('\n', pos);
      if (end == std::string_view::npos) end = text.size();
      ++lineNo;
      lines_.push_back(text.substr(pos, end - pos));
      if (end == text.size()) break;
      pos = end + 1;
    }
  }

  Result<BvhData> parse() {
    // Hierarchy tokens: everything up to the MOTION keyword.
    size_t li = 0;
    for (; li < lines_.size(); ++li) {
      auto toks = tokenizeLine(lines_[li], static_cast<int>(li) + 1);
      if (!toks.empty() && toks[0].text == "MOTION") break;
      for (auto& t : toks) tokens_.push_back(std::move(t));
    }
    const int motionLine = static_cast<int>(li) + 1;
    MC_RETURN_IF_ERROR(parseHierarchy());
    if (li >= lines_.size()) return err(lastLine(), "missing MOTION section");
    MC_RETURN_IF_ERROR(parseMotion(li, motionLine));
    return std::move(data_);
  }

 private:
  Status err(int line, const std::string& what) const {
    return invalidArgument(str("bvh line ", line, ": ", what));
  }
  int lastLine() const { return static_cast<int>(lines_.size()); }
  bool atEnd() const { return next_ >= tokens_.size(); }
  const Token& peek() const { return tokens_[next_]; }
  int here() const { return atEnd() ? lastLine() : peek().line; }

  Status expect(std::string_view word, const std::string& context) {
    if (atEnd()) return dataLoss(str("bvh line ", lastLine(), ": file ends where '", word, "' was expected ", context));
    if (peek().text != word) return err(peek().line, str("expected '", word, "' ", context, ", got '", peek().text, "'"));
    ++next_;
    return Status::ok();
  }

  Status number(double* out, const std::string& what) {
    if (atEnd()) return dataLoss(str("bvh line ", lastLine(), ": file ends where ", what, " was expected"));
    auto v = parseDouble(peek().text);
    if (!v || !std::isfinite(*v)) return err(peek().line, str("'", peek().text, "' is not a number (", what, ")"));
    *out = *v;
    ++next_;
    return Status::ok();
  }

  Status parseHierarchy() {
    MC_RETURN_IF_ERROR(expect("HIERARCHY", "at the start of the file"));
    if (atEnd()) return dataLoss(str("bvh line ", lastLine(), ": file ends before ROOT"));
    if (peek().text != "ROOT") return err(peek().line, str("expected ROOT, got '", peek().text, "'"));
    // Iterative descent: a stack of open joints.
    std::vector<int> stack;
    int channels = 0;
    do {
      const Token kw = peek();
      if (kw.text == "ROOT" || kw.text == "JOINT") {
        if (kw.text == "ROOT" && !stack.empty()) return err(kw.line, "ROOT inside another joint");
        if (kw.text == "JOINT" && stack.empty()) return err(kw.line, "JOINT outside the ROOT");
        if (kw.text == "ROOT" && !data_.joints.empty()) return err(kw.line, "only one ROOT is supported");
        ++next_;
        // The name is the rest of the line (names may contain spaces).
        std::string name;
        while (!atEnd() && peek().line == kw.line && peek().text != "{") {
          name += (name.empty() ? "" : " ") + peek().text;
          ++next_;
        }
        if (name.empty() && atEnd()) return dataLoss(str("bvh line ", kw.line, ": file ends after ", kw.text));
        if (name.empty()) return err(kw.line, str(kw.text, " without a name"));
        MC_RETURN_IF_ERROR(expect("{", str("after ", kw.text, " ", name)));
        BvhJoint j;
        j.name = name;
        j.parent = stack.empty() ? -1 : stack.back();
        j.line = kw.line;
        MC_RETURN_IF_ERROR(expect("OFFSET", str("in ", name)));
        for (int k = 0; k < 3; ++k) MC_RETURN_IF_ERROR(number(&j.offset[k], str("OFFSET of ", name)));
        MC_RETURN_IF_ERROR(expect("CHANNELS", str("in ", name)));
        double n = 0;
        const int countLine = here();
        MC_RETURN_IF_ERROR(number(&n, str("channel count of ", name)));
        if (n != std::floor(n) || n < 0 || n > 6)
          return err(countLine, str("channel count ", n, " of ", name, " is not an integer in 0..6"));
        for (int k = 0; k < static_cast<int>(n); ++k) {
          if (atEnd()) return dataLoss(str("bvh line ", lastLine(), ": file ends inside CHANNELS of ", name));
          auto c = channelFromString(peek().text);
          if (!c)
            return err(peek().line, str("CHANNELS of ", name, " declares ", static_cast<int>(n),
                                        " channels but '", peek().text, "' is not a channel name"));
          for (auto existing : j.channels)
            if (existing == *c) return err(peek().line, str("channel ", peek().text, " repeated in ", name));
          j.channels.push_back(*c);
          ++next_;
        }
        if (!atEnd() && channelFromString(peek().text))
          return err(peek().line, str("CHANNELS of ", name, " lists more than ", static_cast<int>(n), " channels"));
        j.firstChannel = channels;
        channels += static_cast<int>(j.channels.size());
        if (stack.size() >= kMaxDepth) return err(kw.line, "hierarchy nested too deeply");
        stack.push_back(static_cast<int>(data_.joints.size()));
        data_.joints.push_back(std::move(j));
      } else if (kw.text == "End") {
        if (stack.empty()) return err(kw.line, "End Site outside a joint");
        ++next_;
        MC_RETURN_IF_ERROR(expect("Site", "after End"));
        MC_RETURN_IF_ERROR(expect("{", "after End Site"));
        BvhJoint j;
        j.parent = stack.back();
        j.name = data_.joints[static_cast<size_t>(j.parent)].name + "_End";
        j.endSite = true;
        j.line = kw.line;
        j.firstChannel = channels;
        MC_RETURN_IF_ERROR(expect("OFFSET", "in End Site"));
        for (int k = 0; k < 3; ++k) MC_RETURN_IF_ERROR(number(&j.offset[k], "OFFSET of End Site"));
        MC_RETURN_IF_ERROR(expect("}", "closing End Site"));
        data_.joints.push_back(std::move(j));
      } else if (kw.text == "}") {
        if (stack.empty()) return err(kw.line, "unbalanced '}'");
        stack.pop_back();
        ++next_;
      } else {
        return err(kw.line, str("unexpected '", kw.text, "' in HIERARCHY"));
      }
      if (atEnd() && !stack.empty())
        return dataLoss(str("bvh line ", lastLine(), ": file ends inside joint '",
                            data_.joints[static_cast<size_t>(stack.back())].name, "' (missing '}' or MOTION)"));
    } while (!stack.empty() && !atEnd());
    if (!atEnd()) return err(peek().line, str("unexpected '", peek().text, "' after the hierarchy"));
    return Status::ok();
  }

  Status parseMotion(size_t motionIndex, int motionLine) {
    // Header lines "Frames: N" and "Frame Time: dt" (tolerating extra spaces).
    size_t li = motionIndex + 1;
    auto nextNonEmpty = [&]() -> std::optional<size_t> {
      while (li < lines_.size() && trim(lines_[li]).empty()) ++li;
      if (li >= lines_.size()) return std::nullopt;
      return li++;
    };
    auto frames = nextNonEmpty();
    if (!frames) return dataLoss(str("bvh line ", motionLine, ": file ends after MOTION (no 'Frames:')"));
    auto ft = tokenizeLine(lines_[*frames], static_cast<int>(*frames) + 1);
    if (ft.size() != 2 || ft[0].text != "Frames:")
      return err(static_cast<int>(*frames) + 1, "expected 'Frames: <count>'");
    auto n = parseInt(ft[1].text);
    if (!n || *n < 0 || *n > 100000000) return err(ft[1].line, str("'", ft[1].text, "' is not a frame count"));
    auto time = nextNonEmpty();
    if (!time) return dataLoss(str("bvh line ", lastLine(), ": file ends before 'Frame Time:'"));
    auto tt = tokenizeLine(lines_[*time], static_cast<int>(*time) + 1);
    if (tt.size() != 3 || tt[0].text != "Frame" || tt[1].text != "Time:")
      return err(static_cast<int>(*time) + 1, "expected 'Frame Time: <seconds>'");
    auto dt = parseDouble(tt[2].text);
    if (!dt || !(*dt > 0.0) || !std::isfinite(*dt)) return err(tt[2].line, str("'", tt[2].text, "' is not a frame time"));
    data_.frameTime = *dt;
    const int nc = data_.numChannels();
    // Size the matrix only as far as there are lines, so a huge bogus count cannot exhaust memory.
    const size_t available = lines_.size() - li;
    if (static_cast<size_t>(*n) > available)
      return dataLoss(str("bvh line ", lastLine(), ": truncated: ", *n, " frames declared but at most ",
                          available, " lines follow"));
    data_.motion.resize(*n, nc);
    int64_t f = 0;
    for (; f < *n; ++f) {
      auto l = nextNonEmpty();
      if (!l) return dataLoss(str("bvh line ", lastLine(), ": truncated: ", *n, " frames declared, ", f, " found"));
      const int lineNo = static_cast<int>(*l) + 1;
      auto toks = tokenizeLine(lines_[*l], lineNo);
      if (static_cast<int>(toks.size()) != nc)
        return err(lineNo, str("frame ", f, " has ", toks.size(), " values, expected ", nc));
      for (int c = 0; c < nc; ++c) {
        auto v = parseDouble(toks[static_cast<size_t>(c)].text);
        if (!v || !std::isfinite(*v))
          return err(lineNo, str("'", toks[static_cast<size_t>(c)].text, "' is not a number (frame ", f, ")"));
        data_.motion(f, c) = *v;
      }
    }
    if (auto extra = nextNonEmpty())
      return err(static_cast<int>(*extra) + 1, str("more frame lines than the ", *n, " declared"));
    return Status::ok();
  }

  std::vector<std::string_view> lines_;
  std::vector<Token> tokens_;
  size_t next_ = 0;
  BvhData data_;
};

Eigen::Vector3d axisOf(BvhChannel c) {
  switch (c) {
    case BvhChannel::kXposition:
    case BvhChannel::kXrotation: return Eigen::Vector3d::UnitX();
    case BvhChannel::kYposition:
    case BvhChannel::kYrotation: return Eigen::Vector3d::UnitY();
    default: return Eigen::Vector3d::UnitZ();
  }
}

bool isRotation(BvhChannel c) {
  return c == BvhChannel::kXrotation || c == BvhChannel::kYrotation || c == BvhChannel::kZrotation;
}

}  // namespace

const char* toString(BvhChannel c) {
  switch (c) {
    case BvhChannel::kXposition: return "Xposition";
    case BvhChannel::kYposition: return "Yposition";
    case BvhChannel::kZposition: return "Zposition";
    case BvhChannel::kXrotation: return "Xrotation";
    case BvhChannel::kYrotation: return "Yrotation";
    case BvhChannel::kZrotation: return "Zrotation";
  }
  return "?";
}

int BvhData::numChannels() const {
  int n = 0;
  for (const auto& j : joints) n += static_cast<int>(j.channels.size());
  return n;
}

std::optional<int> BvhData::indexOf(std::string_view name) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == name) return static_cast<int>(i);
  }
  return std::nullopt;
}

std::vector<int> BvhData::children(int joint) const {
  std::vector<int> out;
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].parent == joint) out.push_back(static_cast<int>(i));
  }
  return out;
}

Eigen::Matrix3d bvhRotation(const std::vector<BvhChannel>& channels, const double* values) {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (size_t k = 0; k < channels.size(); ++k) {
    if (isRotation(channels[k])) R = R * expSO3(axisOf(channels[k]) * (values[k] * M_PI / 180.0));
  }
  return R;
}

SE3 BvhData::localTransform(int joint, int frame) const {
  const BvhJoint& j = joints.at(static_cast<size_t>(joint));
  if (frame < 0 || j.channels.empty()) return SE3::translation(j.offset);
  MC_CHECK(frame < numFrames(), "frame out of range");
  std::vector<double> v(j.channels.size());
  for (size_t k = 0; k < v.size(); ++k) v[k] = motion(frame, j.firstChannel + static_cast<int>(k));
  Eigen::Vector3d t = j.offset;
  for (size_t k = 0; k < v.size(); ++k) {
    switch (j.channels[k]) {
      case BvhChannel::kXposition: t.x() = v[k]; break;
      case BvhChannel::kYposition: t.y() = v[k]; break;
      case BvhChannel::kZposition: t.z() = v[k]; break;
      default: break;
    }
  }
  return SE3(bvhRotation(j.channels, v.data()), t);
}

std::vector<SE3> BvhData::globalTransforms(int frame) const {
  std::vector<SE3> g(joints.size());
  for (size_t i = 0; i < joints.size(); ++i) {
    const SE3 local = localTransform(static_cast<int>(i), frame);
    g[i] = joints[i].parent < 0 ? local : g[static_cast<size_t>(joints[i].parent)] * local;
  }
  return g;
}

Result<BvhData> parseBvh(std::string_view text) { return Parser(text).parse(); }

Result<BvhData> readBvhFile(const std::string& path) {
  auto text = readFile(path);
  if (!text) return text.status();
  auto r = parseBvh(*text);
  if (!r) return Status(r.status().code(), path + ": " + r.status().message());
  return r;
}

std::string formatBvh(const BvhData& data) {
  std::string out = "HIERARCHY\n";
  auto num = [](double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.6f", v);
    return std::string(buf);
  };
  std::vector<int> order;  // depth-first order used for the motion columns
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const BvhJoint& jt = data.joints[static_cast<size_t>(j)];
    const std::string ind(static_cast<size_t>(depth), '\t');
    const std::string off = str("OFFSET ", num(jt.offset.x()), " ", num(jt.offset.y()), " ", num(jt.offset.z()));
    if (jt.endSite) {
      out += ind + "End Site\n" + ind + "{\n" + ind + "\t" + off + "\n" + ind + "}\n";
      return;
    }
    order.push_back(j);
    out += ind + (jt.parent < 0 ? "ROOT " : "JOINT ") + jt.name + "\n" + ind + "{\n";
    out += ind + "\t" + off + "\n" + ind + "\tCHANNELS " + std::to_string(jt.channels.size());
    for (auto c : jt.channels) out += std::string(" ") + toString(c);
    out += "\n";
    for (int c : data.children(j)) emit(c, depth + 1);
    out += ind + "}\n";
  };
  for (size_t i = 0; i < data.joints.size(); ++i) {
    if (data.joints[i].parent < 0) emit(static_cast<int>(i), 0);
  }
  out += "MOTION\nFrames: " + std::to_string(data.numFrames()) + "\nFrame Time: " + num(data.frameTime) + "\n";
  for (int f = 0; f < data.numFrames(); ++f) {
    std::string line;
    for (int j : order) {
      const BvhJoint& jt = data.joints[static_cast<size_t>(j)];
      for (size_t k = 0; k < jt.channels.size(); ++k) {
        if (!line.empty()) line += ' ';
        line += num(data.motion(f, jt.firstChannel + static_cast<int>(k)));
      }
    }
    out += line + "\n";
  }
  return out;
}

Status writeBvhFile(const std::string& path, const BvhData& data) {
  return writeFileAtomic(path, formatBvh(data));
}

}  // namespace modelcap
