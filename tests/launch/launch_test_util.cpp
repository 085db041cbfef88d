#include "launch_test_util.hpp"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <cstdlib>
#include <filesystem>

#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap::testing {

TempDir::TempDir() {
  std::string tmpl = ::testing::TempDir() + "launch_test_XXXXXX";
  char* p = ::mkdtemp(tmpl.data());
  if (!p) std::abort();
  path_ = std::filesystem::canonical(p).string();
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string TempDir::write(const std::string& name, const std::string& text) const {
  const std::string full = path_ + "/" + name;
  std::filesystem::create_directories(std::filesystem::path(full).parent_path());
  Status s = writeFileAtomic(full, text);
  if (!s.isOk()) std::abort();
  return full;
}

bool CaptureStream::waitForLine(const std::string& line, std::chrono::milliseconds timeout) {
  return waitFor(
      [&](const std::string& t) {
        return startsWith(t, line + "\n") || t.find("\n" + line + "\n") != std::string::npos;
      },
      timeout);
}

std::vector<std::string> lines(const std::string& text) {
  auto out = split(text, '\n');
  if (!out.empty() && out.back().empty()) out.pop_back();
  return out;
}

std::vector<std::string> nodeLines(const std::string& text) {
  std::vector<std::string> out;
  for (auto& l : lines(text))
    if (!startsWith(l, "[launch] ")) out.push_back(l);
  return out;
}

std::string binDir() {
  if (const char* d = std::getenv("MODELCAP_BIN_DIR")) return d;
  return MODELCAP_BIN_DIR;
}

}  // namespace modelcap::testing
