// Small string helpers shared by every area.
#pragma once

#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

namespace modelcap {

// Concatenates anything streamable: str("frame ", 3, " of ", 7).
template <typename... Args>
std::string str(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  return os.str();
}

std::vector<std::string> split(std::string_view s, char sep);
std::string trim(std::string_view s);
bool startsWith(std::string_view s, std::string_view prefix);
bool endsWith(std::string_view s, std::string_view suffix);
std::string join(const std::vector<std::string>& parts, std::string_view sep);

// Strict parses: the whole string must be the number.
std::optional<int64_t> parseInt(std::string_view s);
std::optional<double> parseDouble(std::string_view s);
std::optional<bool> parseBool(std::string_view s);

// 64-bit FNV-1a, stable across runs and machines (schema hashes, seeds).
uint64_t fnv1a64(std::string_view bytes, uint64_t seed = 0xcbf29ce484222325ULL);

// `v` with exactly `digits` decimals ("0.9750"), for tables.
std::string toFixed(double v, int digits);
// "1.5 MiB", "12.3 KiB/s" style sizes for people.
std::string humanBytes(double bytes);

}  // namespace modelcap
