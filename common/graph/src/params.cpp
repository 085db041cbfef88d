#include "modelcap/graph/params.hpp"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "modelcap/core/strings.hpp"

namespace modelcap {

const char* paramTypeName(const ParamValue& v) {
  switch (v.index()) {
    case 0:
      return "bool";
    case 1:
      return "int";
    case 2:
      return "double";
    case 3:
      return "string";
    case 4:
      return "double[]";
    case 5:
      return "string[]";
  }
  return "?";
}

std::string formatParam(const ParamValue& v) {
  std::ostringstream os;
  std::visit(
      [&](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, bool>) {
          os << (x ? "true" : "false");
        } else if constexpr (std::is_same_v<T, std::vector<double>>) {
          os << "[";
          for (size_t i = 0; i < x.size(); ++i) os << (i ? ", " : "") << x[i];
          os << "]";
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
          os << "[";
          for (size_t i = 0; i < x.size(); ++i) os << (i ? ", " : "") << x[i];
          os << "]";
        } else if constexpr (std::is_same_v<T, std::string>) {
          os << '"' << x << '"';
        } else {
          os << x;
        }
      },
      v);
  return os.str();
}

Result<ParamValue> parseParamAs(const ParamValue& like, const std::string& raw) {
  const std::string text = trim(raw);
  switch (like.index()) {
    case 0: {
      auto b = parseBool(text);
      if (!b) return invalidArgument(str("'", text, "' is not a bool (use true or false)"));
      return ParamValue{*b};
    }
    case 1: {
      auto i = parseInt(text);
      if (!i) return invalidArgument(str("'", text, "' is not an integer"));
      return ParamValue{*i};
    }
    case 2: {
      auto d = parseDouble(text);
      if (!d) return invalidArgument(str("'", text, "' is not a number"));
      return ParamValue{*d};
    }
    case 3:
      return ParamValue{raw};
    case 4:
    case 5: {
      std::string body = text;
      if (!body.empty() && body.front() == '[') {
        if (body.back() != ']') return invalidArgument(str("'", text, "' lacks a closing ']'"));
        body = body.substr(1, body.size() - 2);
      }
      if (like.index() == 5) {
        std::vector<std::string> items;
        if (trim(body).empty()) return ParamValue{items};
        for (const auto& part : split(body, ',')) {
          const std::string item = trim(part);
          if (item.empty()) continue;  // "a,b," as before lists were typed
          if (item.find_first_of("[]") != std::string::npos)
            return invalidArgument(str("'", item, "' in '", text, "': lists do not nest"));
          items.push_back(item);
        }
        return ParamValue{items};
      }
      std::vector<double> out;
      if (trim(body).empty()) return ParamValue{out};
      for (const auto& part : split(body, ',')) {
        auto d = parseDouble(trim(part));
        if (!d) return invalidArgument(str("'", part, "' in '", text, "' is not a number"));
        out.push_back(*d);
      }
      return ParamValue{out};
    }
  }
  return internalError("unknown parameter type");
}

Status ParamSet::addOverride(const std::string& spec) {
  auto pos = spec.find('=');
  if (pos == std::string::npos || pos == 0) {
    return invalidArgument(str("--param '", spec, "' is not name=value"));
  }
  overrides_[trim(spec.substr(0, pos))] = spec.substr(pos + 1);
  return Status::ok();
}

ParamValue ParamSet::declareValue(const std::string& name, ParamValue def,
                                  const std::string& description) {
  MC_CHECK(find(name) == nullptr, "parameter '" + name + "' declared twice");
  ParamSpec spec{name, def, def, description, false};
  auto it = overrides_.find(name);
  if (it != overrides_.end()) {
    auto parsed = parseParamAs(def, it->second);
    if (parsed) {
      spec.value = *parsed;
      spec.overridden = true;
    } else {
      errors_.push_back(
          str("parameter '", name, "' (", paramTypeName(def), "): ", parsed.status().message()));
    }
  }
  specs_.push_back(spec);
  return spec.value;
}

bool ParamSet::declare(const std::string& n, bool d, const std::string& desc) {
  return std::get<bool>(declareValue(n, d, desc));
}
int64_t ParamSet::declare(const std::string& n, int64_t d, const std::string& desc) {
  return std::get<int64_t>(declareValue(n, d, desc));
}
int ParamSet::declare(const std::string& n, int d, const std::string& desc) {
  return static_cast<int>(std::get<int64_t>(declareValue(n, int64_t{d}, desc)));
}
double ParamSet::declare(const std::string& n, double d, const std::string& desc) {
  return std::get<double>(declareValue(n, d, desc));
}
std::string ParamSet::declare(const std::string& n, const std::string& d, const std::string& desc) {
  return std::get<std::string>(declareValue(n, d, desc));
}
std::string ParamSet::declare(const std::string& n, const char* d, const std::string& desc) {
  return declare(n, std::string(d), desc);
}
std::vector<double> ParamSet::declare(const std::string& n, const std::vector<double>& d,
                                      const std::string& desc) {
  return std::get<std::vector<double>>(declareValue(n, d, desc));
}

std::vector<std::string> ParamSet::declare(const std::string& n, const std::vector<std::string>& d,
                                           const std::string& desc) {
  return std::get<std::vector<std::string>>(declareValue(n, d, desc));
}

const ParamSpec* ParamSet::find(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

Status ParamSet::check() const {
  std::vector<std::string> errors = errors_;
  for (const auto& [name, value] : overrides_) {
    if (find(name)) continue;
    std::vector<std::string> known;
    for (const auto& s : specs_) known.push_back(s.name);
    errors.push_back(str("unknown parameter '", name, "'",
                         known.empty() ? std::string(" (this node has no parameters)")
                                       : str(" (known: ", join(known, ", "), ")")));
  }
  if (errors.empty()) return Status::ok();
  return invalidArgument(join(errors, "; ") + ". See --help for the parameters.");
}

std::string ParamSet::helpText() const {
  if (specs_.empty()) return "Parameters: none\n";
  size_t w = 4;
  for (const auto& s : specs_) w = std::max(w, s.name.size());
  std::ostringstream os;
  os << "Parameters (--param name=value):\n";
  for (const auto& s : specs_) {
    char buf[256];
    std::snprintf(buf, sizeof buf, "  %-*s %-8s default %-12s ", static_cast<int>(w),
                  s.name.c_str(), paramTypeName(s.defaultValue),
                  formatParam(s.defaultValue).c_str());
    os << buf << s.description << "\n";
  }
  return os.str();
}

}  // namespace modelcap
