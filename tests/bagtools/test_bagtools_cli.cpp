// `modelcap bag` against a live graph: the master, a talker, a listener, the recorder and the
// player as real processes. Every wait is on a condition with a deadline; ports are ephemeral.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include "modelcap/bag/reader.hpp"
#include "modelcap/core/files.hpp"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/master.hpp"
#include "process.hpp"

namespace modelcap {
namespace {

namespace fs = std::filesystem;
using testing::binPath;
using testing::Process;

constexpr int kStartMs = 10000;

fs::path tempDir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / str("modelcap_bagcli_", getpid(), "_", name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

struct Master {
  std::unique_ptr<Process> proc;
  std::string address;
  Master() {
    proc = std::make_unique<Process>(
        std::vector<std::string>{binPath("modelcap"), "master", "--master", "tcp://127.0.0.1:*"});
    auto line = proc->waitForPrefix("modelcap master: listening on ", kStartMs);
    if (line) address = line->substr(line->rfind(' ') + 1);
  }
};

std::unique_ptr<Process> node(const std::string& exe, const std::string& name,
                              const std::string& master, std::vector<std::string> params) {
  std::vector<std::string> argv{binPath(exe), "--name", name, "--master", master};
  for (auto& p : params) {
    argv.push_back("--param");
    argv.push_back(p);
  }
  return std::make_unique<Process>(argv);
}

std::unique_ptr<Process> modelcap(const std::string& master, std::vector<std::string> args) {
  std::vector<std::string> argv{binPath("modelcap")};
  if (!master.empty()) {
    argv.push_back("--master");
    argv.push_back(master);
  }
  argv.insert(argv.end(), args.begin(), args.end());
  return std::make_unique<Process>(argv);
}

// Runs a modelcap command to completion: (exit code, output).
std::pair<int, std::string> run(std::vector<std::string> args, int timeoutMs = 60000) {
  auto p = modelcap("", std::move(args));
  std::string out;
  while (auto line = p->readLine(timeoutMs)) out += *line + "\n";
  auto code = p->waitExit(timeoutMs);
  return {code.value_or(-1), out};
}

bool waitUntil(const std::function<bool()>& cond, int timeoutMs) {
  auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeoutMs);
  while (std::chrono::steady_clock::now() < deadline) {
    if (cond()) return true;
    // Polling the master is the condition; a short pause keeps it from spinning hot.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return cond();
}

// What the recorder's subscription on `topic` has received, as the master knows it.
uint64_t recorderReceived(const std::string& master, const std::string& topic) {
  auto g = queryMaster(master, 1000);
  if (!g) return 0;
  for (const auto& t : g->topics()) {
    if (t.name() != topic) continue;
    std::set<uint64_t> ids;
    for (const auto& s : t.subscribers())
      if (s.node().rfind("/_modelcap_bag/record", 0) == 0) ids.insert(s.id());
    for (const auto& s : t.subscriber_stats())
      if (ids.count(s.id())) return s.received();
  }
  return 0;
}

// Records 500 talker messages on /chatter into `path`. With kill, the recorder is SIGKILLed
// once everything arrived (before it could finish the file); else stopped with SIGINT.
std::string recordChatter(const Master& m, const fs::path& path, bool kill,
                          std::vector<std::string> extra = {}) {
  std::vector<std::string> args{"bag", "record", "-o", path.string(), "/chatter"};
  args.insert(args.end(), extra.begin(), extra.end());
  auto rec = modelcap(m.address, args);
  EXPECT_TRUE(rec->waitForPrefix("recording to ", kStartMs)) << rec->output();
  auto talker = node("modelcap-test-talker", "talker", m.address, {"count=500"});
  EXPECT_EQ(talker->waitExit(30000), 0) << talker->rest();
  // The counts reach the master with the recorder's next heartbeat.
  EXPECT_TRUE(waitUntil([&] { return recorderReceived(m.address, "/chatter") >= 500; }, 15000));
  rec->signal(kill ? SIGKILL : SIGINT);
  auto code = rec->waitExit(15000);
  EXPECT_EQ(code, kill ? 128 + SIGKILL : 0) << rec->rest();
  return rec->rest();
}

int countLines(const std::string& s, const std::string& needle) {
  int n = 0;
  for (const auto& l : split(s, '\n'))
    if (!l.empty() && l.find(needle) != std::string::npos) ++n;
  return n;
}

// Runs tests/bag/interop.mjs MODE ARGS with npm @mcap/core (and protobufjs, which decodes
// Protobuf schemas as Foxglove does), installed on first use into <build>/npm as
// test_bag_interop does. Returns (exit code, output); 200 when npm could not install.
std::pair<int, std::string> interop(const std::string& args) {
  const fs::path npm = fs::path(MODELCAP_BIN_DIR).parent_path() / "npm";
  auto sh = [](const std::string& cmd) {
    int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
  };
  if (!fs::exists(npm / "node_modules/@mcap/core/package.json") ||
      !fs::exists(npm / "node_modules/fzstd") || !fs::exists(npm / "node_modules/lz4js") ||
      !fs::exists(npm / "node_modules/protobufjs/ext/descriptor")) {
    fs::create_directories(npm);
    if (sh("npm install --silent --no-audit --no-fund --prefix '" + npm.string() +
           "' @mcap/core@2 fzstd lz4js protobufjs@7 > '" + (npm / "install.log").string() +
           "' 2>&1") != 0)
      return {200, "npm install failed: see " + (npm / "install.log").string()};
  }
  fs::copy_file(fs::path(MODELCAP_SOURCE_DIR) / "tests/bag/interop.mjs", npm / "interop.mjs",
                fs::copy_options::overwrite_existing);
  const fs::path log = npm / str("interop-", getpid(), ".out");
  int code = sh("cd '" + npm.string() + "' && node interop.mjs " + args + " > '" + log.string() +
                "' 2>&1");
  std::ifstream in(log);
  std::string out((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::remove(log);
  return {code, out};
}

int mcapCoreRead(const fs::path& file, int expected) {
  auto [code, out] = interop("read '" + file.string() + "' " + std::to_string(expected));
  if (code != 0) std::printf("%s", out.c_str());
  return code;
}

TEST(BagCli, RecordInfoCatPlayInterop) {
  Master m;
  ASSERT_FALSE(m.address.empty()) << m.proc->output();
  auto dir = tempDir("record");
  auto bagPath = dir / "chatter.mcap";
  std::string summary = recordChatter(m, bagPath, false);
  EXPECT_NE(summary.find("/chatter [modelcap.msgs.Header]: 500 messages"), std::string::npos)
      << summary;
  EXPECT_NE(summary.find("file: " + bagPath.string()), std::string::npos) << summary;

  auto [infoCode, info] = run({"bag", "info", bagPath.string()});
  EXPECT_EQ(infoCode, 0) << info;
  EXPECT_NE(info.find("/chatter  500 msgs  [modelcap.msgs.Header]"), std::string::npos) << info;
  EXPECT_NE(info.find("messages:    500"), std::string::npos) << info;

  auto [catCode, cat] = run({"bag", "cat", bagPath.string(), "--json"});
  EXPECT_EQ(catCode, 0);
  EXPECT_EQ(countLines(cat, "{\"topic\":\"/chatter\""), 500);
  EXPECT_EQ(countLines(cat, "{"), 500);

  EXPECT_EQ(mcapCoreRead(bagPath, 500), 0);

  auto listener = node("modelcap-test-listener", "listener", m.address, {"expect=500"});
  ASSERT_TRUE(listener->waitForPrefix("ready", kStartMs)) << listener->output();
  auto play = modelcap(
      m.address, {"bag", "play", bagPath.string(), "--rate", "20", "--wait-subscribers", "10"});
  auto played = play->waitExit(60000);
  std::string playOut = play->rest();
  EXPECT_EQ(played, 0) << playOut;
  EXPECT_NE(playOut.find("played 500 messages"), std::string::npos) << playOut;
  auto done = listener->waitForPrefix("done ", 30000);
  ASSERT_TRUE(done) << listener->output();
  EXPECT_NE(done->find("received=500 inorder=1"), std::string::npos) << *done;
}

TEST(BagCli, LatchedMessageFromABusyNodeIsRecordedInAShortRecording) {
  Master m;
  ASSERT_FALSE(m.address.empty()) << m.proc->output();
  // A camera-like node: its calibration latched long ago, its loop busy for 1.5 s at a time,
  // so it answers a new subscription late.
  auto camera = node("modelcap-test-talker", "camera", m.address,
                     {"topic=/calibration", "count=1", "latch=true", "hold=true", "stall_ms=1500"});
  ASSERT_TRUE(camera->waitForPrefix("sent 1", kStartMs)) << camera->output();
  auto dir = tempDir("latched");
  auto rec = modelcap(m.address, {"bag", "record", "-o", (dir / "short.mcap").string(),
                                  "/calibration", "/nobody"});
  ASSERT_TRUE(rec->waitForPrefix("recording to ", kStartMs)) << rec->output();
  rec->signal(SIGINT);  // at once: a very short recording
  EXPECT_EQ(rec->waitExit(15000), 0) << rec->rest();
  const std::string out = rec->rest();
  EXPECT_NE(out.find("/calibration [modelcap.msgs.Header]: 1 messages"), std::string::npos) << out;
  EXPECT_NE(out.find("no message on /nobody (no publisher appeared)"), std::string::npos) << out;
  EXPECT_EQ(out.find("no message on /calibration"), std::string::npos) << out;
}

TEST(BagCli, FoxgloveSchemasBesideOursAreDecodedByFoxglovesLibraries) {
  auto dir = tempDir("foxglove");
  const std::string in = std::string(MODELCAP_SOURCE_DIR) + "/bags/studio_still.mcap";
  const std::string out = (dir / "still_foxglove.mcap").string();
  auto [code, said] = run({"bag", "export", in, "--format", "foxglove", "--out", out});
  ASSERT_EQ(code, 0) << said;
  EXPECT_NE(said.find("20 Foxglove messages"), std::string::npos) << said;
  auto [vcode, verified] = run({"bag", "verify", out});
  EXPECT_EQ(vcode, 0) << verified;
  // @mcap/core reads the file, protobufjs decodes each foxglove.* channel from the schema
  // the file carries, and the script checks what the Image and 3D panels need.
  auto [jcode, decoded] = interop("foxglove '" + out + "'");
  ASSERT_EQ(jcode, 0) << decoded;
  EXPECT_NE(decoded.find("\"foxglove.CameraCalibration\":4"), std::string::npos) << decoded;
  EXPECT_NE(decoded.find("\"foxglove.FrameTransforms\":4"), std::string::npos) << decoded;
  // 4 camera images, 4 ground-truth masks and 4 ground-truth label maps.
  EXPECT_NE(decoded.find("\"foxglove.CompressedImage\":12"), std::string::npos) << decoded;
  for (const char* t : {"world->studio", "studio->front", "studio->left", "studio->back",
                        "studio->right"})
    EXPECT_NE(decoded.find(t), std::string::npos) << t << " in " << decoded;
  // The bag's own messages are all there too.
  auto messagesOf = [](const std::string& text) {
    std::smatch m;
    return std::regex_search(text, m, std::regex("messages: +(\\d+)")) ? std::stol(m[1]) : -1L;
  };
  const long before = messagesOf(run({"bag", "info", in}).second);
  ASSERT_GT(before, 0);
  EXPECT_EQ(messagesOf(run({"bag", "info", out}).second), before + 20);

  // What is wrong is said.
  auto [c1, s1] = run({"bag", "export", in, "--format", "foxglove", "--out", out, "--topic", "/x"});
  EXPECT_EQ(c1, 1);
  EXPECT_NE(s1.find("leave out --topic"), std::string::npos) << s1;
  auto [c2, s2] = run({"bag", "export", out, "--format", "foxglove", "--out", out});
  EXPECT_EQ(c2, 1);
  EXPECT_NE(s2.find("is the input"), std::string::npos) << s2;
  auto [c3, s3] = run({"bag", "export", in, "--format", "png", "--out", out});
  EXPECT_EQ(c3, 1) << s3;
}

TEST(BagCli, RecordWithFoxgloveAddsTheirSchemasLive) {
  Master m;
  ASSERT_FALSE(m.address.empty()) << m.proc->output();
  auto dir = tempDir("foxglove_record");
  const std::string out = (dir / "live.mcap").string();
  auto rec = modelcap(m.address, {"bag", "record", "-o", out, "--foxglove",
                                  "/camera/side/calibration"});
  ASSERT_TRUE(rec->waitForPrefix("recording to ", kStartMs)) << rec->output();
  auto pub = modelcap(m.address,
                      {"topic", "pub", "/camera/side/calibration", "modelcap.msgs.CameraCalibration",
                       "header { frame_id: \"side\" } width: 640 height: 480 "
                       "K: [500, 0, 320, 0, 500, 240, 0, 0, 1] dist: [0.1, 0, 0, 0, 0] "
                       "R: [0, 0, -1, 0, 1, 0, 1, 0, 0] t: [0, -1.2, 4]",
                       "--count", "1"});
  EXPECT_EQ(pub->waitExit(15000), 0) << pub->rest();
  EXPECT_TRUE(waitUntil([&] { return recorderReceived(m.address, "/camera/side/calibration") >= 1; },
                        15000));
  rec->signal(SIGINT);
  EXPECT_EQ(rec->waitExit(15000), 0) << rec->rest();
  const std::string summary = rec->rest();
  EXPECT_NE(summary.find("/foxglove/camera/side/calibration [foxglove.CameraCalibration]: 1"),
            std::string::npos)
      << summary;
  EXPECT_NE(summary.find("/foxglove/tf [foxglove.FrameTransforms]: 1"), std::string::npos)
      << summary;
  auto [jcode, decoded] = interop("foxglove '" + out + "'");
  ASSERT_EQ(jcode, 0) << decoded;
  EXPECT_NE(decoded.find("studio->side"), std::string::npos) << decoded;
}

TEST(BagCli, KilledRecorderIsRecoverable) {
  Master m;
  ASSERT_FALSE(m.address.empty()) << m.proc->output();
  auto dir = tempDir("killed");
  auto bagPath = dir / "killed.mcap";
  recordChatter(m, bagPath, true, {"--chunk-size", "1024", "--compression", "lz4"});
  // Messages in the complete chunks the recorder flushed before it died.
  auto src = bag::FileSource::open(bagPath.string());
  ASSERT_TRUE(src.isOk());
  bag::StreamReader sr(**src);
  bag::StreamRecord r;
  uint64_t complete = 0;
  for (;;) {
    auto n = sr.next(r);
    if (!n || !*n) break;
    if (std::holds_alternative<bag::Message>(r.record)) ++complete;
  }
  EXPECT_GT(complete, 400u);  // at most the open chunk (~20 messages) is lost
  EXPECT_LE(complete, 500u);

  auto [infoCode, info] = run({"bag", "info", bagPath.string()});
  EXPECT_NE(infoCode, 0);
  EXPECT_NE(info.find("offset"), std::string::npos) << info;
  auto [playCode, playOut] = run({"bag", "play", bagPath.string(), "--master", m.address});
  EXPECT_NE(playCode, 0);
  EXPECT_NE(playOut.find("offset"), std::string::npos) << playOut;

  auto fixed = dir / "fixed.mcap";
  auto [code, out] = run({"bag", "recover", bagPath.string(), fixed.string()});
  EXPECT_EQ(code, 0) << out;
  EXPECT_NE(out.find("kept:"), std::string::npos) << out;
  EXPECT_NE(out.find("dropped:"), std::string::npos) << out;
  auto reader = bag::McapReader::open(fixed.string());
  ASSERT_TRUE(reader.isOk()) << reader.status().message();
  EXPECT_TRUE((*reader)->indexed());
  EXPECT_EQ((*reader)->info().messageCount, complete);
  EXPECT_EQ(mcapCoreRead(fixed, static_cast<int>(complete)), 0);
}

TEST(BagCli, CorruptFilesFailWithOffset) {
  auto dir = tempDir("corrupt");
  {
    std::ofstream f(dir / "junk.mcap", std::ios::binary);
    f << std::string("\x89MCAP0\r\n", 8) << std::string(40, '\x01');
  }
  auto [code, out] = run({"bag", "info", (dir / "junk.mcap").string()});
  EXPECT_NE(code, 0);
  EXPECT_NE(out.find("offset"), std::string::npos) << out;
  auto [pcode, pout] = run({"bag", "play", (dir / "junk.mcap").string()});
  EXPECT_NE(pcode, 0);
  EXPECT_NE(pout.find("offset"), std::string::npos) << pout;
  auto [mcode, mout] = run({"bag", "info", (dir / "missing.mcap").string()});
  EXPECT_NE(mcode, 0);
  EXPECT_NE(mout.find("no such file"), std::string::npos) << mout;
  auto [rcode, rout] = run({"bag", "record", "-o", (dir / "x.mcap").string()});
  EXPECT_NE(rcode, 0);
  EXPECT_NE(rout.find("--all"), std::string::npos) << rout;
  // Not MCAP at all: said what it looks like, and no recovery is offered.
  {
    std::ofstream f(dir / "picture.mcap", std::ios::binary);
    f << std::string("\x89PNG\r\n\x1a\n", 8) << std::string(40, '\0');
  }
  auto [gcode, gout] = run({"bag", "info", (dir / "picture.mcap").string()});
  EXPECT_EQ(gcode, 1);
  EXPECT_NE(gout.find("not an MCAP file (a PNG image)"), std::string::npos) << gout;
  EXPECT_EQ(gout.find("recover"), std::string::npos) << gout;
}

TEST(BagCli, VerifyChecksEveryRecordAndMessage) {
  const std::string good = (fs::path(MODELCAP_SOURCE_DIR) / "bags/studio_still.mcap").string();
  auto [code, out] = run({"bag", "verify", good});
  EXPECT_EQ(code, 0) << out;
  EXPECT_NE(out.find("decoded with their Protobuf schema"), std::string::npos) << out;
  EXPECT_NE(out.find("verdict:     sound"), std::string::npos) << out;
  // One bit flipped in a message payload inside a chunk: the chunk's CRC fails; 'bag info'
  // (the summary alone) would not see it.
  auto dir = tempDir("verify");
  std::string bytes = readFile(good).value();
  bytes[bytes.size() / 2] ^= 0x01;
  {
    std::ofstream f(dir / "flipped.mcap", std::ios::binary);
    f << bytes;
  }
  auto [fcode, fout] = run({"bag", "verify", (dir / "flipped.mcap").string()});
  EXPECT_EQ(fcode, 1) << fout;
  EXPECT_NE(fout.find("CRC mismatch"), std::string::npos) << fout;
  EXPECT_NE(fout.find("problem(s)"), std::string::npos) << fout;
  // Cut short: said.
  {
    std::ofstream f(dir / "cut.mcap", std::ios::binary);
    f << bytes.substr(0, bytes.size() / 3);
  }
  auto [ccode, cout] = run({"bag", "verify", (dir / "cut.mcap").string()});
  EXPECT_EQ(ccode, 1) << cout;
  EXPECT_NE(cout.find("cut short"), std::string::npos) << cout;
}

TEST(Cli, UsageErrorsExitOne) {
  // CLI11's own codes (105 for a missing file, 109 for an unknown option) are not ours.
  auto [code, out] = run({"launch", "/nonexistent/launch.yaml"});
  EXPECT_EQ(code, 1) << out;
  EXPECT_NE(out.find("/nonexistent/launch.yaml"), std::string::npos) << out;
  auto [ucode, uout] = run({"bag", "info", "--no-such-option"});
  EXPECT_EQ(ucode, 1) << uout;
  auto [hcode, hout] = run({"--help"});
  EXPECT_EQ(hcode, 0) << hout;
}

}  // namespace
}  // namespace modelcap
