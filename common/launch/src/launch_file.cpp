#include "modelcap/launch/launch_file.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <set>

#include <yaml-cpp/yaml.h>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

namespace fs = std::filesystem;

std::string SourceLocation::str() const {
  return modelcap::str(file, ":", line, ":", column);
}

const MachineSpec* LaunchPlan::findMachine(const std::string& name) const {
  for (const auto& m : machines)
    if (m.name == name) return &m;
  return nullptr;
}

size_t editDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string shellQuote(const std::string& word) {
  if (!word.empty() &&
      word.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                             "_-./=:,+@%") == std::string::npos)
    return word;
  std::string out = "'";
  for (char c : word) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

namespace internal {
namespace {

// The closest candidate within a small edit distance, or "".
std::string closest(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  size_t bestD = std::max<size_t>(2, word.size() / 3) + 1;
  for (const auto& c : candidates) {
    size_t d = editDistance(word, c);
    if (d < bestD) {
      bestD = d;
      best = c;
    }
  }
  return best;
}

std::string didYouMean(const std::string& word, const std::vector<std::string>& candidates,
                       const std::string& otherwise) {
  std::string c = closest(word, candidates);
  if (!c.empty()) return str("did you mean '", c, "'?");
  return otherwise;
}

std::string listWords(const std::vector<std::string>& words) {
  std::vector<std::string> q;
  for (const auto& w : words) q.push_back("'" + w + "'");
  return q.empty() ? "(none)" : join(q, ", ");
}

bool isIdentifier(const std::string& s, bool allowDots) {
  if (s.empty()) return false;
  if (!(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_')) return false;
  for (char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || (allowDots && c == '.') ||
          c == '-'))
      return false;
  }
  return true;
}

// Normalises "studio_a" or "/lab/studio_a/" to "/lab/studio_a"; nullopt when malformed.
std::optional<std::string> normaliseNamespace(const std::string& ns) {
  std::string out;
  for (const auto& part : split(ns, '/')) {
    if (part.empty()) continue;
    if (!isIdentifier(part, false)) return std::nullopt;
    out += "/" + part;
  }
  return out;
}

struct FileCtx {
  std::string path;  // absolute, normalised
  std::string dir;
  std::map<std::string, std::string> args;
  std::vector<std::string> declared;
};

struct Scope {
  std::string ns;
  std::string machine;
};

class Loader {
 public:
  explicit Loader(const LoadOptions& o) : opts_(o) {
    if (!opts_.getEnv) {
      opts_.getEnv = [](const std::string& name) -> std::optional<std::string> {
        const char* v = std::getenv(name.c_str());
        if (!v) return std::nullopt;
        return std::string(v);
      };
    }
  }

  Result<LaunchPlan> load(const std::string& path, const std::map<std::string, std::string>& args);

 private:
  // An error at a YAML node of a file, in compiler style, with a hint line.
  Status err(const FileCtx& f, const YAML::Mark& m, const std::string& msg,
             const std::string& hint) const {
    return errAt(f.path, m, msg, hint);
  }
  static Status errAt(const std::string& file, const YAML::Mark& m, const std::string& msg,
                      const std::string& hint) {
    std::string s = str(file, ":", m.line + 1, ":", m.column + 1, ": error: ", msg);
    if (!hint.empty()) s += "\n  hint: " + hint;
    return invalidArgument(s);
  }
  SourceLocation loc(const FileCtx& f, const YAML::Mark& m) const {
    return {f.path, m.line + 1, m.column + 1};
  }

  Status checkKeys(const FileCtx& f, const YAML::Node& map, const std::string& what,
                   const std::vector<std::string>& allowed) const;
  Status expectMap(const FileCtx& f, const YAML::Node& n, const std::string& what) const;
  Result<std::string> scalar(const FileCtx& f, const YAML::Node& n, const std::string& what) const;
  Result<std::string> subst(const FileCtx& f, const YAML::Node& n, const std::string& text) const;
  Result<std::string> value(const FileCtx& f, const YAML::Node& n, const std::string& what) const;
  Result<bool> boolValue(const FileCtx& f, const YAML::Node& n, const std::string& what) const;
  Result<double> numberValue(const FileCtx& f, const YAML::Node& n, const std::string& what,
                             double min) const;

  Status loadFile(const std::string& path, const std::map<std::string, std::string>& args,
                  const std::map<std::string, YAML::Mark>& argMarks, const FileCtx* parent,
                  const YAML::Mark& includeMark, const Scope& scope, bool topLevel);
  Status readArgs(FileCtx& f, const YAML::Node& n, const std::map<std::string, std::string>& given,
                  const std::map<std::string, YAML::Mark>& argMarks, const FileCtx* parent,
                  const YAML::Mark& includeMark, bool topLevel);
  Status readMachines(const FileCtx& f, const YAML::Node& n);
  Status readMaster(const FileCtx& f, const YAML::Node& n);
  Status readEntries(const FileCtx& f, const YAML::Node& root, const Scope& scope);
  Status readNodes(const FileCtx& f, const YAML::Node& n, const Scope& scope);
  Status readNode(const FileCtx& f, const YAML::Node& n, const Scope& scope);
  Status readIncludes(const FileCtx& f, const YAML::Node& n, const Scope& scope);
  Status readGroups(const FileCtx& f, const YAML::Node& n, const Scope& scope);
  Status readGroup(const FileCtx& f, const YAML::Node& n, const Scope& scope);
  Result<Scope> scopeFrom(const FileCtx& f, const YAML::Node& n, const Scope& scope);
  Status finish();

  LoadOptions opts_;
  LaunchPlan plan_;
  std::vector<std::string> stack_;
  std::map<std::string, SourceLocation> nodeNames_;
  struct MachineRef {
    std::string name;
    std::string file;
    YAML::Mark mark;
  };
  std::vector<MachineRef> machineRefs_;  // checked once every file is read
  struct PendingExe {
    size_t node;
    FileCtx file;
    YAML::Mark mark;
  };
  std::vector<PendingExe> pendingExe_;
  bool masterAddressGiven_ = false;
};

const char* typeName(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Scalar:
      return "a scalar";
    case YAML::NodeType::Null:
      return "nothing (null)";
    default:
      return "undefined";
  }
}

Status Loader::checkKeys(const FileCtx& f, const YAML::Node& map, const std::string& what,
                         const std::vector<std::string>& allowed) const {
  std::set<std::string> seen;
  for (auto it = map.begin(); it != map.end(); ++it) {
    const YAML::Node k = it->first;
    if (!k.IsScalar()) return err(f, k.Mark(), str("a key in ", what, " must be a word"), "");
    const std::string key = k.Scalar();
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
      return err(f, k.Mark(), str("unknown key '", key, "' in ", what),
                 didYouMean(key, allowed, str("allowed keys: ", listWords(allowed))));
    }
    if (!seen.insert(key).second)
      return err(f, k.Mark(), str("duplicate key '", key, "' in ", what), "keep only one of them");
  }
  return Status::ok();
}

Status Loader::expectMap(const FileCtx& f, const YAML::Node& n, const std::string& what) const {
  if (n.IsMap()) return Status::ok();
  return err(f, n.Mark(), str(what, " must be a map, not ", typeName(n)),
             "write it as 'key: value' lines indented under it");
}

Result<std::string> Loader::scalar(const FileCtx& f, const YAML::Node& n,
                                   const std::string& what) const {
  if (n.IsScalar()) return n.Scalar();
  if (n.IsNull()) return std::string();
  return err(f, n.Mark(), str(what, " must be a single value, not ", typeName(n)),
             n.IsSequence() ? "remove the [ ] or the '- ' items" : "remove the nested keys");
}

// Replaces $(arg NAME), $(env NAME) and $(env NAME DEFAULT); "$$(" is a literal "$(".
Result<std::string> Loader::subst(const FileCtx& f, const YAML::Node& n,
                                  const std::string& text) const {
  std::string out;
  const std::string kForms = "write $(arg NAME), $(env NAME) or $(env NAME DEFAULT)";
  size_t i = 0;
  while (i < text.size()) {
    if (text.compare(i, 3, "$$(") == 0) {
      out += "$(";
      i += 3;
      continue;
    }
    if (text.compare(i, 2, "$(") != 0) {
      out += text[i++];
      continue;
    }
    size_t close = text.find(')', i + 2);
    size_t nested = text.find("$(", i + 2);
    if (close == std::string::npos)
      return err(f, n.Mark(), str("unterminated substitution in '", text, "'"),
                 "close it with ')'; " + kForms);
    if (nested != std::string::npos && nested < close)
      return err(f, n.Mark(), str("nested substitution in '", text, "'"),
                 "substitutions cannot contain substitutions; " + kForms);
    std::vector<std::string> words;
    for (const auto& w : split(text.substr(i + 2, close - i - 2), ' '))
      if (!w.empty()) words.push_back(w);
    const std::string whole = text.substr(i, close - i + 1);
    if (words.empty()) return err(f, n.Mark(), str("empty substitution '", whole, "'"), kForms);
    if (words[0] == "arg") {
      if (words.size() != 2)
        return err(f, n.Mark(), str("malformed substitution '", whole, "'"),
                   "$(arg NAME) takes exactly one name");
      auto it = f.args.find(words[1]);
      if (it == f.args.end())
        return err(
            f, n.Mark(), str("unknown argument '", words[1], "' in '", whole, "'"),
            didYouMean(words[1], f.declared,
                       str("declare it under 'args:' first; declared: ", listWords(f.declared))));
      out += it->second;
    } else if (words[0] == "env") {
      if (words.size() < 2)
        return err(f, n.Mark(), str("malformed substitution '", whole, "'"),
                   "$(env NAME) or $(env NAME DEFAULT)");
      auto v = opts_.getEnv(words[1]);
      if (v) {
        out += *v;
      } else if (words.size() >= 3) {
        out += join(std::vector<std::string>(words.begin() + 2, words.end()), " ");
      } else {
        return err(f, n.Mark(), str("environment variable '", words[1], "' is not set"),
                   str("set it, or give a default: $(env ", words[1], " DEFAULT)"));
      }
    } else {
      return err(f, n.Mark(), str("unknown substitution '", whole, "'"),
                 didYouMean(words[0], {"arg", "env"}, kForms));
    }
    i = close + 1;
  }
  return out;
}

Result<std::string> Loader::value(const FileCtx& f, const YAML::Node& n,
                                  const std::string& what) const {
  auto s = scalar(f, n, what);
  if (!s) return s.status();
  return subst(f, n, *s);
}

Result<bool> Loader::boolValue(const FileCtx& f, const YAML::Node& n,
                               const std::string& what) const {
  auto s = value(f, n, what);
  if (!s) return s.status();
  if (*s == "true" || *s == "True" || *s == "yes") return true;
  if (*s == "false" || *s == "False" || *s == "no") return false;
  return err(f, n.Mark(), str(what, " must be true or false, not '", *s, "'"),
             "write true or false");
}

Result<double> Loader::numberValue(const FileCtx& f, const YAML::Node& n, const std::string& what,
                                   double min) const {
  auto s = value(f, n, what);
  if (!s) return s.status();
  auto d = parseDouble(*s);
  if (!d || *d < min)
    return err(f, n.Mark(), str(what, " must be a number >= ", min, ", not '", *s, "'"),
               "write a plain number such as 0.5");
  return *d;
}

Result<LaunchPlan> Loader::load(const std::string& path,
                                const std::map<std::string, std::string>& args) {
  MC_RETURN_IF_ERROR(loadFile(path, args, {}, nullptr, YAML::Mark(), Scope{}, true));
  MC_RETURN_IF_ERROR(finish());
  return std::move(plan_);
}

Status Loader::loadFile(const std::string& path, const std::map<std::string, std::string>& args,
                        const std::map<std::string, YAML::Mark>& argMarks, const FileCtx* parent,
                        const YAML::Mark& includeMark, const Scope& scope, bool topLevel) {
  FileCtx f;
  std::error_code ec;
  fs::path abs = fs::absolute(path, ec).lexically_normal();
  f.path = abs.string();
  f.dir = abs.parent_path().string();
  if (std::find(stack_.begin(), stack_.end(), f.path) != stack_.end()) {
    std::vector<std::string> chain;
    for (auto it = std::find(stack_.begin(), stack_.end(), f.path); it != stack_.end(); ++it)
      chain.push_back(fs::path(*it).filename().string());
    chain.push_back(abs.filename().string());
    return err(*parent, includeMark, str("include cycle: ", join(chain, " -> ")),
               "remove one of these includes");
  }
  auto text = readFile(f.path);
  if (!text) {
    if (parent)
      return err(*parent, includeMark, str("cannot read included file '", f.path, "'"),
                 "the path is relative to the including file's folder");
    return notFound(str(f.path, ": cannot read launch file: ", text.status().message()));
  }
  YAML::Node doc;
  try {
    doc = YAML::Load(*text);
  } catch (const YAML::Exception& e) {
    return err(f, e.mark, str("YAML syntax error: ", e.msg),
               "check indentation, colons and quotes around this place");
  }
  if (doc.IsNull()) doc = YAML::Node(YAML::NodeType::Map);
  const YAML::Node root = doc;  // const: lookups never insert keys
  MC_RETURN_IF_ERROR(expectMap(f, root, "a launch file"));
  MC_RETURN_IF_ERROR(checkKeys(f, root, "the launch file",
                               {"args", "nodes", "machines", "include", "group", "master"}));
  stack_.push_back(f.path);
  MC_RETURN_IF_ERROR(readArgs(f, root["args"], args, argMarks, parent, includeMark, topLevel));
  if (root["machines"]) MC_RETURN_IF_ERROR(readMachines(f, root["machines"]));
  if (root["master"]) {
    // Only the top-level file's master counts; an included file's lets it run alone.
    if (topLevel) MC_RETURN_IF_ERROR(readMaster(f, root["master"]));
  }
  Status s = readEntries(f, root, scope);
  stack_.pop_back();
  return s;
}

Status Loader::readArgs(FileCtx& f, const YAML::Node& n,
                        const std::map<std::string, std::string>& given,
                        const std::map<std::string, YAML::Mark>& argMarks, const FileCtx* parent,
                        const YAML::Mark& includeMark, bool topLevel) {
  if (n && !n.IsSequence())
    return err(f, n.Mark(), str("'args' must be a list, not ", typeName(n)),
               "write each argument as '- name: NAME' with optional default and description");
  // Unknown arguments first: they are usually a misspelt required one.
  std::vector<std::string> names;
  if (n && n.IsSequence())
    for (const auto& a : n)
      if (a.IsMap() && a["name"] && a["name"].IsScalar()) names.push_back(a["name"].Scalar());
  for (const auto& [k, v] : given) {
    if (std::find(names.begin(), names.end(), k) != names.end()) continue;
    std::string hint = didYouMean(k, names, str("declared arguments: ", listWords(names)));
    if (parent) {
      auto m = argMarks.find(k);
      return err(*parent, m != argMarks.end() ? m->second : includeMark,
                 str("argument '", k, "' is not declared by '", f.path, "'"), hint);
    }
    YAML::Mark at = n ? n.Mark() : YAML::Mark();
    if (!n) at.line = at.column = 0;
    return err(f, at,
               str("the command line gives argument '", k, "' (", k, ":=", v,
                   "), which the file does not declare in 'args'"),
               hint);
  }
  if (n) {
    if (!n.IsSequence())
      return err(f, n.Mark(), str("'args' must be a list, not ", typeName(n)),
                 "write each argument as '- name: NAME' with optional default and description");
    for (const auto& a : n) {
      MC_RETURN_IF_ERROR(expectMap(f, a, "an argument"));
      MC_RETURN_IF_ERROR(checkKeys(f, a, "an argument", {"name", "default", "description"}));
      if (!a["name"]) return err(f, a.Mark(), "an argument needs a 'name'", "add 'name: NAME'");
      auto name = scalar(f, a["name"], "an argument's name");
      if (!name) return name.status();
      if (!isIdentifier(*name, false))
        return err(f, a["name"].Mark(), str("bad argument name '", *name, "'"),
                   "use letters, digits and '_', starting with a letter");
      if (f.args.count(*name) ||
          std::find(f.declared.begin(), f.declared.end(), *name) != f.declared.end())
        return err(f, a["name"].Mark(), str("argument '", *name, "' is declared twice"),
                   "keep only one declaration");
      LaunchArgSpec spec;
      spec.name = *name;
      if (a["description"]) {
        auto d = scalar(f, a["description"], "a description");
        if (!d) return d.status();
        spec.description = *d;
      }
      if (a["default"]) {
        auto d = value(f, a["default"], "a default");  // may use earlier args and env
        if (!d) return d.status();
        spec.defaultValue = *d;
      }
      auto g = given.find(*name);
      if (g != given.end()) {
        spec.value = g->second;
      } else if (spec.defaultValue) {
        spec.value = *spec.defaultValue;
      } else {
        std::string hint = topLevel ? str("pass ", *name, ":=VALUE on the command line")
                                    : str("pass it from the include: 'args: {", *name,
                                          ": VALUE}', or give it a default");
        Status s =
            err(f, a["name"].Mark(), str("required argument '", *name, "' is not given"), hint);
        if (parent)
          s = invalidArgument(s.message() + "\n  included from " + loc(*parent, includeMark).str());
        return s;
      }
      f.declared.push_back(*name);
      f.args[*name] = spec.value;
      if (topLevel) plan_.args.push_back(spec);
    }
  }
  return Status::ok();
}

Status Loader::readMachines(const FileCtx& f, const YAML::Node& n) {
  if (!n.IsSequence())
    return err(f, n.Mark(), str("'machines' must be a list, not ", typeName(n)),
               "write each machine as '- name: NAME' with address, master, default");
  for (const auto& m : n) {
    MC_RETURN_IF_ERROR(expectMap(f, m, "a machine"));
    MC_RETURN_IF_ERROR(checkKeys(f, m, "a machine",
                                 {"name", "address", "host", "master", "default", "description"}));
    if (!m["name"]) return err(f, m.Mark(), "a machine needs a 'name'", "add 'name: NAME'");
    MachineSpec spec;
    auto name = value(f, m["name"], "a machine's name");
    if (!name) return name.status();
    if (!isIdentifier(*name, false))
      return err(f, m["name"].Mark(), str("bad machine name '", *name, "'"),
                 "use letters, digits, '_' and '-'");
    spec.name = *name;
    if (m["address"] && m["host"])
      return err(f, m["host"].Mark(), "give either 'address' or 'host', not both",
                 "they mean the same");
    const YAML::Node addr = m["address"] ? m["address"] : m["host"];
    if (addr) {
      auto a = value(f, addr, "an address");
      if (!a) return a.status();
      spec.address = *a;
    }
    if (m["master"]) {
      auto b = boolValue(f, m["master"], "'master'");
      if (!b) return b.status();
      spec.runsMaster = *b;
    }
    if (m["default"]) {
      auto b = boolValue(f, m["default"], "'default'");
      if (!b) return b.status();
      spec.isDefault = *b;
    }
    spec.location = loc(f, m.Mark());
    if (const MachineSpec* old = plan_.findMachine(spec.name)) {
      if (old->address != spec.address || old->runsMaster != spec.runsMaster ||
          old->isDefault != spec.isDefault)
        return err(f, m["name"].Mark(),
                   str("machine '", spec.name, "' is already declared differently at ",
                       old->location.str()),
                   "declare each machine once (an included file may repeat it identically)");
      continue;
    }
    for (const auto& o : plan_.machines) {
      if (spec.runsMaster && o.runsMaster)
        return err(f, m["master"].Mark(),
                   str("machine '", o.name, "' already runs the master (", o.location.str(), ")"),
                   "one machine runs the master");
      if (spec.isDefault && o.isDefault)
        return err(f, m["default"].Mark(),
                   str("machine '", o.name, "' is already the default (", o.location.str(), ")"),
                   "one machine is the default");
    }
    plan_.machines.push_back(spec);
  }
  return Status::ok();
}

Status Loader::readMaster(const FileCtx& f, const YAML::Node& n) {
  MC_RETURN_IF_ERROR(expectMap(f, n, "'master'"));
  MC_RETURN_IF_ERROR(checkKeys(f, n, "'master'", {"address", "machine", "start"}));
  plan_.master.location = loc(f, n.Mark());
  if (n["address"]) {
    auto a = value(f, n["address"], "the master address");
    if (!a) return a.status();
    if (!startsWith(*a, "tcp://") && !startsWith(*a, "ipc://"))
      return err(f, n["address"].Mark(), str("bad master address '", *a, "'"),
                 "write tcp://HOST:PORT, e.g. tcp://127.0.0.1:11411");
    plan_.master.address = *a;
    masterAddressGiven_ = true;
  }
  if (n["machine"]) {
    auto m = value(f, n["machine"], "the master machine");
    if (!m) return m.status();
    plan_.master.machine = *m;
    machineRefs_.push_back({*m, f.path, n["machine"].Mark()});
  }
  if (n["start"]) {
    auto s = value(f, n["start"], "'start'");
    if (!s) return s.status();
    if (*s == "auto")
      plan_.master.start = MasterStart::kAuto;
    else if (*s == "never")
      plan_.master.start = MasterStart::kNever;
    else
      return err(f, n["start"].Mark(), str("'start' must be auto or never, not '", *s, "'"),
                 didYouMean(*s, {"auto", "never"}, "auto: start one when none is reachable"));
  }
  return Status::ok();
}

Status Loader::readEntries(const FileCtx& f, const YAML::Node& root, const Scope& scope) {
  // Document order decides the start order of nodes, includes and groups.
  for (auto it = root.begin(); it != root.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (key == "nodes") {
      MC_RETURN_IF_ERROR(readNodes(f, it->second, scope));
    } else if (key == "include") {
      MC_RETURN_IF_ERROR(readIncludes(f, it->second, scope));
    } else if (key == "group") {
      MC_RETURN_IF_ERROR(readGroups(f, it->second, scope));
    }
  }
  return Status::ok();
}

Status Loader::readNodes(const FileCtx& f, const YAML::Node& n, const Scope& scope) {
  if (!n.IsSequence())
    return err(f, n.Mark(), str("'nodes' must be a list, not ", typeName(n)),
               "write each node as '- executable: NAME' under 'nodes:'");
  for (const auto& node : n) MC_RETURN_IF_ERROR(readNode(f, node, scope));
  return Status::ok();
}

Status Loader::readNode(const FileCtx& f, const YAML::Node& n, const Scope& scope) {
  MC_RETURN_IF_ERROR(expectMap(f, n, "a node"));
  MC_RETURN_IF_ERROR(checkKeys(f, n, "a node",
                               {"executable", "name", "parameters", "remaps", "args", "env",
                                "respawn", "required", "machine"}));
  NodeSpec spec;
  spec.location = loc(f, n.Mark());
  if (!n["executable"])
    return err(f, n.Mark(), "a node needs an 'executable'", "add 'executable: modelcap-NODE'");
  auto exe = value(f, n["executable"], "'executable'");
  if (!exe) return exe.status();
  if (exe->empty())
    return err(f, n["executable"].Mark(), "'executable' is empty", "name the node's program");
  spec.executable = *exe;
  if (n["name"]) {
    auto name = value(f, n["name"], "'name'");
    if (!name) return name.status();
    spec.baseName = *name;
  } else {
    std::string base = fs::path(spec.executable).filename().string();
    spec.baseName = startsWith(base, "modelcap-") ? base.substr(9) : base;
    for (char& c : spec.baseName)
      if (c == '-') c = '_';
  }
  if (!isIdentifier(spec.baseName, false) || spec.baseName.find('-') != std::string::npos)
    return err(f, n["name"] ? n["name"].Mark() : n.Mark(),
               str("bad node name '", spec.baseName, "'"),
               "use letters, digits and '_', starting with a letter; groups add the namespace");
  spec.nameSpace = scope.ns;
  spec.name = scope.ns.empty() ? spec.baseName : scope.ns + "/" + spec.baseName;
  {
    auto it = nodeNames_.find(spec.name);
    if (it != nodeNames_.end())
      return err(f, n["name"] ? n["name"].Mark() : n.Mark(),
                 str("duplicate node name '", spec.name, "' (first at ", it->second.str(), ")"),
                 "give one of them another 'name', or put them in groups with different "
                 "namespaces");
  }

  if (const YAML::Node p = n["parameters"]) {
    MC_RETURN_IF_ERROR(expectMap(f, p, "'parameters'"));
    for (auto it = p.begin(); it != p.end(); ++it) {
      const std::string key = it->first.Scalar();
      if (!isIdentifier(key, true))
        return err(f, it->first.Mark(), str("bad parameter name '", key, "'"),
                   "use letters, digits, '_' and '.'");
      const YAML::Node v = it->second;
      std::string text;
      if (v.IsSequence()) {
        std::vector<std::string> items;
        for (const auto& item : v) {
          if (!item.IsScalar())
            return err(f, item.Mark(),
                       str("parameter '", key, "': list items must be single values, not ",
                           typeName(item)),
                       "parameters are scalars or flat lists");
          auto s = subst(f, item, item.Scalar());
          if (!s) return s.status();
          if (s->find(',') != std::string::npos)
            return err(f, item.Mark(),
                       str("parameter '", key, "': the list item '", *s, "' holds a comma"),
                       "a node reads lists as comma-separated: give each value as its own item");
          items.push_back(*s);
        }
        text = "[" + join(items, ",") + "]";
      } else if (v.IsMap()) {
        return err(f, v.Mark(), str("parameter '", key, "' must be a value or a list, not a map"),
                   str("flatten it: '", key, ".SUBKEY: VALUE'"));
      } else {
        auto s = value(f, v, str("parameter '", key, "'"));
        if (!s) return s.status();
        text = *s;
      }
      spec.parameters.emplace_back(key, text);
    }
  }
  if (const YAML::Node r = n["remaps"]) {
    MC_RETURN_IF_ERROR(expectMap(f, r, "'remaps'"));
    for (auto it = r.begin(); it != r.end(); ++it) {
      auto from = value(f, it->first, "a remap source");
      if (!from) return from.status();
      auto to = value(f, it->second, str("the remap of '", *from, "'"));
      if (!to) return to.status();
      if (from->empty() || to->empty())
        return err(f, it->first.Mark(), "a remap needs a topic on both sides",
                   "write '/from/topic: /to/topic'");
      // In a namespace both sides are made absolute inside it (the node resolves the names
      // it uses against --namespace, and remaps apply to resolved names); "//x" is the
      // global "/x".
      auto inNamespace = [&](const std::string& topic) {
        if (startsWith(topic, "//")) return topic.substr(1);
        if (scope.ns.empty()) return topic;
        return scope.ns + (startsWith(topic, "/") ? "" : "/") + topic;
      };
      const std::string source = inNamespace(*from);
      const std::string target = inNamespace(*to);
      spec.remaps.emplace_back(source, target);
    }
  }
  if (const YAML::Node a = n["args"]) {
    if (!a.IsSequence())
      return err(f, a.Mark(), str("a node's 'args' must be a list, not ", typeName(a)),
                 "write args: [--flag, value]");
    for (const auto& item : a) {
      auto s = value(f, item, "an argument");
      if (!s) return s.status();
      spec.extraArgs.push_back(*s);
    }
  }
  if (const YAML::Node e = n["env"]) {
    MC_RETURN_IF_ERROR(expectMap(f, e, "'env'"));
    for (auto it = e.begin(); it != e.end(); ++it) {
      const std::string key = it->first.Scalar();
      if (!isIdentifier(key, false) || key.find('-') != std::string::npos)
        return err(f, it->first.Mark(), str("bad environment variable name '", key, "'"),
                   "use letters, digits and '_'");
      auto s = value(f, it->second, str("env '", key, "'"));
      if (!s) return s.status();
      spec.env.emplace_back(key, *s);
    }
  }
  if (const YAML::Node r = n["respawn"]) {
    if (r.IsMap()) {
      MC_RETURN_IF_ERROR(
          checkKeys(f, r, "'respawn'", {"delay", "backoff", "max_restarts", "max_delay"}));
      spec.respawn.enabled = true;
      if (r["delay"]) {
        auto d = numberValue(f, r["delay"], "'delay'", 0.0);
        if (!d) return d.status();
        spec.respawn.delaySec = *d;
      }
      if (r["backoff"]) {
        auto d = numberValue(f, r["backoff"], "'backoff'", 1.0);
        if (!d) return d.status();
        spec.respawn.backoff = *d;
      }
      if (r["max_delay"]) {
        auto d = numberValue(f, r["max_delay"], "'max_delay'", 0.0);
        if (!d) return d.status();
        spec.respawn.maxDelaySec = *d;
      }
      spec.respawn.maxDelaySec = std::max(spec.respawn.maxDelaySec, spec.respawn.delaySec);
      if (r["max_restarts"]) {
        auto s = value(f, r["max_restarts"], "'max_restarts'");
        if (!s) return s.status();
        auto v = parseInt(*s);
        if (!v || *v < -1)
          return err(f, r["max_restarts"].Mark(),
                     str("'max_restarts' must be a whole number >= 0 (or -1), not '", *s, "'"),
                     "-1 or leaving it out means unlimited");
        spec.respawn.maxRestarts = static_cast<int>(*v);
      }
    } else {
      auto b = boolValue(f, r, "'respawn'");
      if (!b) {
        return err(f, r.Mark(), "'respawn' must be true, false or a map",
                   "write respawn: {delay: 1.0, backoff: 2.0, max_restarts: 5}");
      }
      spec.respawn.enabled = *b;
    }
  }
  if (n["required"]) {
    auto b = boolValue(f, n["required"], "'required'");
    if (!b) return b.status();
    spec.required = *b;
  }
  spec.machine = scope.machine;
  if (n["machine"]) {
    auto m = value(f, n["machine"], "'machine'");
    if (!m) return m.status();
    spec.machine = *m;
  }
  if (!spec.machine.empty()) {
    machineRefs_.push_back({spec.machine, f.path, n["machine"] ? n["machine"].Mark() : n.Mark()});
  }
  nodeNames_[spec.name] = spec.location;
  plan_.nodes.push_back(std::move(spec));
  pendingExe_.push_back({plan_.nodes.size() - 1, f, n["executable"].Mark()});
  return Status::ok();
}

Result<Scope> Loader::scopeFrom(const FileCtx& f, const YAML::Node& n, const Scope& scope) {
  Scope out = scope;
  if (n["namespace"]) {
    auto ns = value(f, n["namespace"], "'namespace'");
    if (!ns) return ns.status();
    auto norm = normaliseNamespace(*ns);
    if (!norm || norm->empty())
      return err(f, n["namespace"].Mark(), str("bad namespace '", *ns, "'"),
                 "write /name or /a/b with letters, digits and '_'");
    out.ns = scope.ns + *norm;
  }
  if (n["machine"]) {
    auto m = value(f, n["machine"], "'machine'");
    if (!m) return m.status();
    out.machine = *m;
  }
  return out;
}

Status Loader::readIncludes(const FileCtx& f, const YAML::Node& n, const Scope& scope) {
  std::vector<YAML::Node> entries;
  if (n.IsSequence()) {
    for (const auto& e : n) entries.push_back(e);
  } else {
    entries.push_back(n);
  }
  for (const auto& e : entries) {
    YAML::Node fileNode;
    std::map<std::string, std::string> args;
    std::map<std::string, YAML::Mark> argMarks;
    Scope inner = scope;
    if (e.IsScalar()) {
      fileNode = e;
    } else {
      if (!e.IsMap())
        return err(f, e.Mark(), str("an include must be a file name or a map, not ", typeName(e)),
                   "write '- file: other.yaml' with optional args, namespace, machine");
      MC_RETURN_IF_ERROR(checkKeys(f, e, "an include", {"file", "args", "namespace", "machine"}));
      if (!e["file"])
        return err(f, e.Mark(), "an include needs a 'file'", "add 'file: other.yaml'");
      fileNode = e["file"];
      if (const YAML::Node a = e["args"]) {
        MC_RETURN_IF_ERROR(expectMap(f, a, "an include's 'args'"));
        for (auto it = a.begin(); it != a.end(); ++it) {
          const std::string key = it->first.Scalar();
          auto v = value(f, it->second, str("argument '", key, "'"));
          if (!v) return v.status();
          args[key] = *v;
          argMarks[key] = it->first.Mark();
        }
      }
      auto s = scopeFrom(f, e, scope);
      if (!s) return s.status();
      inner = *s;
    }
    auto file = value(f, fileNode, "'file'");
    if (!file) return file.status();
    fs::path p(*file);
    if (p.is_relative()) p = fs::path(f.dir) / p;
    Status s = loadFile(p.string(), args, argMarks, &f, fileNode.Mark(), inner, false);
    if (!s.isOk()) {
      const std::string via = "\n  included from " + loc(f, fileNode.Mark()).str();
      if (!startsWith(s.message(), f.path + ":") && s.message().find(via) == std::string::npos)
        return Status(s.code(), s.message() + via);
      return s;
    }
  }
  return Status::ok();
}

Status Loader::readGroups(const FileCtx& f, const YAML::Node& n, const Scope& scope) {
  if (n.IsSequence()) {
    for (const auto& g : n) MC_RETURN_IF_ERROR(readGroup(f, g, scope));
    return Status::ok();
  }
  return readGroup(f, n, scope);
}

Status Loader::readGroup(const FileCtx& f, const YAML::Node& n, const Scope& scope) {
  MC_RETURN_IF_ERROR(expectMap(f, n, "a group"));
  MC_RETURN_IF_ERROR(
      checkKeys(f, n, "a group", {"namespace", "machine", "nodes", "include", "group"}));
  auto inner = scopeFrom(f, n, scope);
  if (!inner) return inner.status();
  return readEntries(f, n, *inner);
}

Status Loader::finish() {
  std::vector<std::string> names;
  for (const auto& m : plan_.machines) names.push_back(m.name);
  for (const auto& r : machineRefs_) {
    if (!plan_.findMachine(r.name))
      return errAt(r.file, r.mark, str("unknown machine '", r.name, "'"),
                   didYouMean(r.name, names,
                              str("declare it under 'machines:'; declared: ", listWords(names))));
  }
  // Where the master runs: `master.machine` or the machine marked `master: true`.
  for (const auto& m : plan_.machines) {
    if (!m.runsMaster) continue;
    if (!plan_.master.machine.empty() && plan_.master.machine != m.name)
      return invalidArgument(str(plan_.master.location.str(), ": error: master.machine is '",
                                 plan_.master.machine, "' but machine '", m.name,
                                 "' says 'master: true' (", m.location.str(),
                                 ")\n  hint: name one machine"));
    plan_.master.machine = m.name;
  }
  if (!plan_.master.machine.empty()) {
    for (auto& m : plan_.machines)
      if (m.name == plan_.master.machine) m.runsMaster = true;
  }
  if (!masterAddressGiven_) {
    const MachineSpec* mm = plan_.findMachine(plan_.master.machine);
    if (mm && !mm->address.empty()) {
      plan_.master.address = str("tcp://", mm->address, ":11411");
    } else if (auto env = opts_.getEnv("MODELCAP_MASTER"); env && !env->empty()) {
      plan_.master.address = *env;
    } else {
      plan_.master.address = "tcp://127.0.0.1:11411";
    }
  }
  std::string defaultMachine;
  for (const auto& m : plan_.machines)
    if (m.isDefault) defaultMachine = m.name;
  for (auto& node : plan_.nodes)
    if (node.machine.empty()) node.machine = defaultMachine;

  for (const auto& pe : pendingExe_) {
    NodeSpec& node = plan_.nodes[pe.node];
    auto path = findExecutable(node.executable, pe.file.dir, opts_);
    if (path) {
      node.executablePath = *path;
    } else if (opts_.requireExecutables &&
               (opts_.machine.empty() || node.machine == opts_.machine)) {
      std::vector<std::string> known;
      std::vector<std::string> dirs = executableDirs(opts_);
      for (const auto& d : dirs) {
        std::error_code ec;
        for (const auto& e : fs::directory_iterator(d, ec)) known.push_back(e.path().filename());
      }
      std::vector<std::string> places = dirs;
      if (opts_.searchPath) {
        const char* path = std::getenv("PATH");
        places.push_back(str("the folders of PATH (", path ? path : "unset", ")"));
      }
      const std::string where =
          places.empty() ? " (no folder to look in)" : str(": looked in ", join(places, ", "));
      return err(
          pe.file, pe.mark,
          str("executable '", node.executable, "' of node '", node.name, "' not found", where),
          didYouMean(node.executable, known,
                     "build it, fix the name, or give a path; --print validates a file "
                     "without executables"));
    }
    node.argv.clear();
    node.argv.push_back(node.executablePath.empty() ? node.executable : node.executablePath);
    node.argv.insert(node.argv.end(), {"--name", node.name});
    if (!node.nameSpace.empty()) node.argv.insert(node.argv.end(), {"--namespace", node.nameSpace});
    node.argv.insert(node.argv.end(), {"--master", plan_.master.address});
    for (const auto& [k, v] : node.parameters)
      node.argv.insert(node.argv.end(), {"--param", k + "=" + v});
    for (const auto& [from, to] : node.remaps)
      node.argv.insert(node.argv.end(), {"--remap", from + ":=" + to});
    node.argv.insert(node.argv.end(), node.extraArgs.begin(), node.extraArgs.end());
    // Launch-provided variables first; the node's own `env:` may override them.
    std::vector<std::pair<std::string, std::string>> env = {
        {"MODELCAP_MASTER", plan_.master.address}};
    if (const MachineSpec* m = plan_.findMachine(node.machine); m && !m->address.empty())
      env.emplace_back("MODELCAP_HOST", m->address);
    for (const auto& kv : node.env) {
      auto it = std::find_if(env.begin(), env.end(), [&](auto& e) { return e.first == kv.first; });
      if (it != env.end())
        it->second = kv.second;
      else
        env.push_back(kv);
    }
    node.env = env;
  }
  return Status::ok();
}

}  // namespace
}  // namespace internal

Result<LaunchPlan> loadLaunchFile(const std::string& path,
                                  const std::map<std::string, std::string>& args,
                                  const LoadOptions& options) {
  internal::Loader loader(options);
  auto plan = loader.load(path, args);
  if (plan) {
    std::error_code ec;
    plan->file = fs::absolute(path, ec).lexically_normal().string();
  }
  return plan;
}

Result<std::map<std::string, std::string>> parseLaunchArgs(const std::vector<std::string>& words) {
  std::map<std::string, std::string> out;
  for (const auto& w : words) {
    size_t pos = w.find(":=");
    if (pos == std::string::npos || pos == 0)
      return invalidArgument(str("launch argument '", w, "' must look like name:=value"));
    std::string name = w.substr(0, pos);
    if (!out.emplace(name, w.substr(pos + 2)).second)
      return invalidArgument(str("launch argument '", name, "' is given twice"));
  }
  return out;
}

std::vector<const NodeSpec*> selectNodes(const LaunchPlan& plan, const std::string& machine) {
  std::vector<const NodeSpec*> out;
  for (const auto& n : plan.nodes)
    if (machine.empty() || n.machine == machine) out.push_back(&n);
  return out;
}

bool masterRunsHere(const LaunchPlan& plan, const std::string& machine) {
  if (plan.master.start == MasterStart::kNever) return false;
  return machine.empty() || plan.master.machine.empty() || plan.master.machine == machine;
}

namespace {
bool isExecutableFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec) && ::access(p.c_str(), X_OK) == 0;
}
}  // namespace

std::vector<std::string> executableDirs(const LoadOptions& options) {
  std::vector<std::string> dirs;
  if (options.searchSelfDir) {
    std::error_code ec;
    fs::path self = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) dirs.push_back(self.parent_path().string());
  }
  dirs.insert(dirs.end(), options.binDirs.begin(), options.binDirs.end());
  return dirs;
}

std::optional<std::string> findExecutable(const std::string& name, const std::string& baseDir,
                                          const LoadOptions& options) {
  if (name.find('/') != std::string::npos) {
    fs::path p(name);
    if (p.is_relative()) p = fs::path(baseDir) / p;
    if (isExecutableFile(p)) return fs::absolute(p).lexically_normal().string();
    return std::nullopt;
  }
  std::vector<std::string> dirs = executableDirs(options);
  if (options.searchPath) {
    if (const char* path = std::getenv("PATH"))
      for (const auto& d : split(path, ':'))
        if (!d.empty()) dirs.push_back(d);
  }
  for (const auto& d : dirs) {
    fs::path p = fs::path(d) / name;
    if (isExecutableFile(p)) return fs::absolute(p).lexically_normal().string();
  }
  return std::nullopt;
}

std::string formatPlan(const LaunchPlan& plan, const std::string& machine) {
  std::ostringstream os;
  os << "launch file: " << plan.file << "\n";
  if (!plan.args.empty()) {
    os << "args:\n";
    for (const auto& a : plan.args) {
      os << "  " << a.name << " = " << shellQuote(a.value);
      if (!a.defaultValue)
        os << "  (required)";
      else if (*a.defaultValue != a.value)
        os << "  (default " << shellQuote(*a.defaultValue) << ")";
      if (!a.description.empty()) os << "  # " << a.description;
      os << "\n";
    }
  }
  os << "master: " << plan.master.address;
  if (!plan.master.machine.empty()) os << " on machine " << plan.master.machine;
  os << " (start: " << (plan.master.start == MasterStart::kAuto ? "auto" : "never") << ")";
  if (!machine.empty())
    os << (masterRunsHere(plan, machine) ? " [started here if unreachable]" : " [elsewhere]");
  os << "\n";
  if (!plan.machines.empty()) {
    os << "machines:\n";
    for (const auto& m : plan.machines) {
      os << "  " << m.name;
      if (!m.address.empty()) os << " address " << m.address;
      if (m.runsMaster) os << " [master]";
      if (m.isDefault) os << " [default]";
      os << "\n";
    }
  }
  auto nodes = selectNodes(plan, machine);
  os << "nodes (" << nodes.size();
  if (!machine.empty()) os << " on machine " << machine;
  os << "):\n";
  for (const NodeSpec* n : nodes) {
    os << "  " << n->name;
    if (!n->machine.empty()) os << " [machine " << n->machine << "]";
    if (n->required) os << " [required]";
    if (n->respawn.enabled) {
      os << " [respawn delay " << n->respawn.delaySec << "s backoff " << n->respawn.backoff
         << " max_delay " << n->respawn.maxDelaySec << "s max_restarts ";
      if (n->respawn.maxRestarts < 0)
        os << "unlimited";
      else
        os << n->respawn.maxRestarts;
      os << "]";
    }
    if (n->executablePath.empty()) os << " [executable not found]";
    os << "\n    argv:";
    for (const auto& a : n->argv) os << " " << shellQuote(a);
    os << "\n    env:";
    for (const auto& [k, v] : n->env) os << " " << k << "=" << shellQuote(v);
    os << "\n    from: " << n->location.str() << "\n";
  }
  return os.str();
}

}  // namespace modelcap
