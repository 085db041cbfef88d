// Interoperability with npm @mcap/core (test-time only): files we write must read in
// @mcap/core's McapIndexedReader and McapStreamReader with CRC validation, and files its
// McapWriter writes must read here. Installs @mcap/core@2, fzstd and lz4js into
// <build>/npm on first use (needs npm and the registry); fails, never skips, without them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "bag_test_util.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/writer.hpp"
#include "modelcap/core/files.hpp"

using namespace modelcap;
using namespace modelcap::bag;
namespace fs = std::filesystem;

namespace {

const fs::path kNpmDir = fs::path(MODELCAP_BIN_DIR).parent_path() / "npm";

int run(const std::string& cmd) {
  int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

// Returns "" when ready, else why not.
std::string prepareNode() {
  if (run("node --version > /dev/null 2>&1") != 0) return "node is not installed";
  if (!fs::exists(kNpmDir / "node_modules/@mcap/core/package.json") ||
      !fs::exists(kNpmDir / "node_modules/fzstd") || !fs::exists(kNpmDir / "node_modules/lz4js")) {
    if (run("npm --version > /dev/null 2>&1") != 0) return "npm is not installed";
    fs::create_directories(kNpmDir);
    const std::string cmd = "npm install --silent --no-audit --no-fund --prefix '" + kNpmDir.string() +
                            "' @mcap/core@2 fzstd lz4js > '" + (kNpmDir / "install.log").string() +
                            "' 2>&1";
    if (run(cmd) != 0) return "npm install failed, see " + (kNpmDir / "install.log").string();
  }
  // ESM resolves packages next to the script: run a copy from the npm folder.
  fs::copy_file(fs::path(__FILE__).parent_path() / "interop.mjs", kNpmDir / "interop.mjs",
                fs::copy_options::overwrite_existing);
  return "";
}

}  // namespace

class BagInterop : public ::testing::TestWithParam<Compression> {};

TEST_P(BagInterop, McapCoreReadsOurFiles) {
  const std::string why = prepareNode();
  ASSERT_EQ(why, "") << "cannot run the @mcap/core interop test: " << why;
  // Add a big message (own chunk) and an attachment + metadata through a second writer.
  const fs::path file = kNpmDir / (std::string("ours_") + (GetParam() == Compression::kNone ? "none"
                                   : GetParam() == Compression::kLz4 ? "lz4" : "zstd") + ".mcap");
  {
    WriterOptions o;
    o.compression = GetParam();
    o.chunkSize = 3000;
    auto w = McapWriter::open(file.string(), o).value();
    uint16_t c = w->addProtobufTopic("/camera/front/image", "modelcap.msgs.Image", "fds").value();
    for (uint32_t i = 0; i < 50; ++i) {
      ASSERT_TRUE(w->write(c, i, 1000 + (i * 7919) % 50, 0, std::string(100 + i * 97, char('a' + i % 26))).isOk());
    }
    ASSERT_TRUE(w->addAttachment({5, 6, "calibration.yaml", "text/yaml", "K: [1,0,0]", 0}).isOk());
    ASSERT_TRUE(w->addMetadata({"run", {{"git", "abc"}}}).isOk());
    ASSERT_TRUE(w->write(c, 50, 2000, 0, std::string(10000, 'z')).isOk());
    ASSERT_TRUE(w->close().isOk());
  }
  EXPECT_EQ(run("cd '" + kNpmDir.string() + "' && node interop.mjs read '" + file.string() + "' 51"), 0);
}

TEST(BagInterop, WeReadMcapCoreFiles) {
  const std::string why = prepareNode();
  ASSERT_EQ(why, "") << "cannot run the @mcap/core interop test: " << why;
  const fs::path file = kNpmDir / "theirs.mcap";
  ASSERT_EQ(run("cd '" + kNpmDir.string() + "' && node interop.mjs write '" + file.string() + "'"), 0);
  auto r = McapReader::open(file.string());
  ASSERT_TRUE(r.isOk()) << r.status().toString();
  EXPECT_TRUE(r.value()->indexed());
  EXPECT_EQ(r.value()->channels().size(), 2u);
  EXPECT_EQ(r.value()->statistics().messageCount, 100u);
  uint64_t last = 0;
  int n = 0;
  ASSERT_TRUE(r.value()->forEach({}, [&](const MessageView& m) {
    EXPECT_GE(m.message.logTime, last);
    last = m.message.logTime;
    EXPECT_EQ(m.message.data, "message " + std::to_string(m.message.sequence));
    return ++n, true;
  }).isOk());
  EXPECT_EQ(n, 100);
  auto bytes = readFile(file.string()).value();
  size_t streamed = 0;
  EXPECT_TRUE(modelcap::bag::testing::streamAll(bytes, &streamed).isOk());
  EXPECT_EQ(streamed, 100u);
}

INSTANTIATE_TEST_SUITE_P(AllCodecs, BagInterop,
                         ::testing::Values(Compression::kNone, Compression::kLz4,
                                           Compression::kZstd),
                         [](const auto& info) {
                           return std::string(info.param == Compression::kNone  ? "none"
                                              : info.param == Compression::kLz4 ? "lz4"
                                                                                : "zstd");
                         });
