// Graph names: topics and nodes, namespaces and remapping.
#pragma once

#include <map>
#include <string>

#include "modelcap/core/status.hpp"

namespace modelcap {

// A valid name is '/'-separated words of [A-Za-z0-9_] (the first word may not start with a
// digit); "~" and relative names are resolved against a namespace.
Status validateName(const std::string& name);

// Resolves `name` against namespace `ns` ("/" or "/studio_a"): "image" -> "/studio_a/image";
// "/clock" stays absolute. The result has no trailing '/' and no "//".
Result<std::string> resolveName(const std::string& ns, const std::string& name);

// Topic remapping: resolved name -> resolved name, applied after resolution.
class Remaps {
 public:
  // Adds "from:=to" (both resolved against ns).
  Status add(const std::string& ns, const std::string& spec);
  std::string apply(const std::string& resolved) const;
  const std::map<std::string, std::string>& map() const { return map_; }

 private:
  std::map<std::string, std::string> map_;
};

}  // namespace modelcap
