#include "modelcap/graph/names.hpp"

#include <cctype>

#include "modelcap/core/strings.hpp"

namespace modelcap {

Status validateName(const std::string& name) {
  if (name.empty()) return invalidArgument("a name may not be empty");
  std::string body = name;
  if (body[0] == '/') body = body.substr(1);
  if (body.empty()) return Status::ok();
  for (const auto& word : split(body, '/')) {
    if (word.empty()) return invalidArgument(str("'", name, "' has an empty part ('//' or a trailing '/')"));
    for (char c : word) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) {
        return invalidArgument(str("'", name, "' contains '", c,
                                   "': use letters, digits, '_' and '-' between '/'"));
      }
    }
  }
  return Status::ok();
}

Result<std::string> resolveName(const std::string& ns, const std::string& name) {
  std::string n = name;
  if (!n.empty() && n[0] == '~') n = n.substr(1);
  while (n.size() > 1 && n.back() == '/') n.pop_back();
  std::string full;
  if (!n.empty() && n[0] == '/') {
    full = n;
  } else {
    std::string base = ns.empty() ? "/" : ns;
    if (base[0] != '/') base = "/" + base;
    while (base.size() > 1 && base.back() == '/') base.pop_back();
    full = base == "/" ? "/" + n : base + "/" + n;
  }
  MC_RETURN_IF_ERROR(validateName(full));
  return full;
}

Status Remaps::add(const std::string& ns, const std::string& spec) {
  auto pos = spec.find(":=");
  if (pos == std::string::npos) {
    return invalidArgument(str("remap '", spec, "' is not FROM:=TO"));
  }
  auto from = resolveName(ns, spec.substr(0, pos));
  if (!from) return from.status();
  auto to = resolveName(ns, spec.substr(pos + 2));
  if (!to) return to.status();
  map_[*from] = *to;
  return Status::ok();
}

std::string Remaps::apply(const std::string& resolved) const {
  auto it = map_.find(resolved);
  return it == map_.end() ? resolved : it->second;
}

}  // namespace modelcap
