// File helpers that report failures as Status, never as exceptions or crashes.
#pragma once

#include <string>

#include "modelcap/core/status.hpp"

namespace modelcap {

Result<std::string> readFile(const std::string& path);
// Writes through a temporary file and renames it, so a crash never leaves half a file.
Status writeFileAtomic(const std::string& path, const std::string& bytes);

}  // namespace modelcap
