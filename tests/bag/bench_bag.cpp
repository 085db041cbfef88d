// Bag throughput: writing 1920x1080x3 (6.2 MB) frames with no compression against a plain
// write(2) of the same bytes in the same run (target >= 0.8x), zstd and lz4 rows, reading
// against a plain pread(2) of the file into one reused buffer.
// Writes go to the page cache of TMPDIR's file system, whose writeback makes single runs
// vary by +-30 %: each benchmark runs 5 repetitions, interleaved at random with the others
// (so both sides of a ratio see the same disk weather), and the tables use medians; the
// previous iteration's file is removed outside the timed region.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <random>
#include <set>
#include <vector>

#include "bench_support.hpp"
#include "modelcap/bag/reader.hpp"
#include "modelcap/bag/writer.hpp"

using namespace modelcap::bag;

namespace {

constexpr size_t kFrame = 1920 * 1080 * 3;
constexpr int kFramesPerFile = 16;

const std::string& frame() {
  static const std::string f = [] {
    std::string s(kFrame, '\0');
    std::mt19937 rng(3);
    // A camera-like image: smooth gradients plus noise (compresses a little).
    for (size_t i = 0; i < s.size(); ++i) s[i] = static_cast<char>((i / 3 % 1920) / 8 + rng() % 8);
    return s;
  }();
  return f;
}

std::string benchPath(const char* name) {
  return (std::filesystem::temp_directory_path() / name).string();
}

// Removes the file a previous iteration left, outside the timed region (freeing ~100 MB of
// page cache is not what is measured).
void removeUntimed(benchmark::State& state, const std::string& path) {
  state.PauseTiming();
  std::error_code ec;
  std::filesystem::remove(path, ec);
  state.ResumeTiming();
}

void BM_PlainWrite(benchmark::State& state) {
  const std::string path = benchPath("bench_plain.bin");
  for (auto _ : state) {
    removeUntimed(state, path);
    int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    for (int i = 0; i < kFramesPerFile; ++i) {
      if (::write(fd, frame().data(), kFrame) != static_cast<ssize_t>(kFrame)) state.SkipWithError("write");
    }
    ::close(fd);
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}

bool writeBagFile(const std::string& path, Compression c) {
  WriterOptions o;
  o.compression = c;
  auto w = McapWriter::open(path, o);
  if (!w) return false;
  auto ch = (*w)->addProtobufTopic("/camera/front/image", "modelcap.msgs.Image", "fds");
  if (!ch) return false;
  bool ok = true;
  for (int i = 0; i < kFramesPerFile; ++i) ok = (*w)->write(*ch, i, 1000 + i, 1000 + i, frame()).isOk() && ok;
  return (*w)->close().isOk() && ok;
}

void writeBag(benchmark::State& state, Compression c, const char* name) {
  const std::string path = benchPath(name);
  for (auto _ : state) {
    removeUntimed(state, path);
    if (!writeBagFile(path, c)) state.SkipWithError("write");
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}

void BM_BagWriteNone(benchmark::State& s) { writeBag(s, Compression::kNone, "bench_none.mcap"); }
void BM_BagWriteLz4(benchmark::State& s) { writeBag(s, Compression::kLz4, "bench_lz4.mcap"); }
void BM_BagWriteZstd(benchmark::State& s) { writeBag(s, Compression::kZstd, "bench_zstd.mcap"); }

// The file a read benchmark reads, written once per process (whatever order the
// benchmarks run in).
std::string readInput(Compression c, const char* name) {
  static std::set<std::string> written;
  const std::string path = benchPath(name);
  if (!written.count(path) && writeBagFile(path, c)) written.insert(path);
  return path;
}

// Baseline for reading: the bag file's bytes with pread(2) into one reused buffer.
void BM_PlainRead(benchmark::State& state) {
  const std::string path = readInput(Compression::kNone, "bench_read_none.mcap");
  std::vector<char> buf(kFrame);
  for (auto _ : state) {
    int fd = ::open(path.c_str(), O_RDONLY);
    off_t off = 0;
    for (ssize_t n; (n = ::pread(fd, buf.data(), buf.size(), off)) > 0;) off += n;
    ::close(fd);
    benchmark::DoNotOptimize(buf.data());
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}

void readBag(benchmark::State& state, Compression c, const char* name) {
  const std::string path = readInput(c, name);
  for (auto _ : state) {
    auto r = McapReader::open(path);
    if (!r) {
      state.SkipWithError("open");
      break;
    }
    size_t n = 0;
    // Borrowed: the payload is read in place, as a player or exporter would use it.
    if (!r.value()->forEachBorrowed({}, [&](const BorrowedMessage& m) { return n += m.message.data.size(), true; }).isOk()) {
      state.SkipWithError("read");
    }
    benchmark::DoNotOptimize(n);
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}
void BM_BagReadNone(benchmark::State& s) { readBag(s, Compression::kNone, "bench_read_none.mcap"); }
void BM_BagReadLz4(benchmark::State& s) { readBag(s, Compression::kLz4, "bench_read_lz4.mcap"); }
void BM_BagReadZstd(benchmark::State& s) { readBag(s, Compression::kZstd, "bench_read_zstd.mcap"); }

}  // namespace

#define BAG_BENCH(fn) \
  BENCHMARK(fn)->Unit(benchmark::kMillisecond)->UseRealTime()->Repetitions(5)->ReportAggregatesOnly(true)
BAG_BENCH(BM_PlainWrite);
BAG_BENCH(BM_BagWriteNone);
BAG_BENCH(BM_BagWriteLz4);
BAG_BENCH(BM_BagWriteZstd);
BAG_BENCH(BM_PlainRead);
BAG_BENCH(BM_BagReadNone);
BAG_BENCH(BM_BagReadLz4);
BAG_BENCH(BM_BagReadZstd);

int main(int argc, char** argv) {
  // Interleave the repetitions unless the command line says otherwise.
  std::vector<char*> args(argv, argv + argc);
  bool interleaveGiven = false;
  for (int i = 1; i < argc; ++i)
    interleaveGiven = interleaveGiven || std::strstr(argv[i], "random_interleaving") != nullptr;
  static char interleave[] = "--benchmark_enable_random_interleaving=true";
  if (!interleaveGiven) args.insert(args.begin() + 1, interleave);
  int n = static_cast<int>(args.size());
  args.push_back(nullptr);
  using modelcap::bench::addRatio;
  addRatio({"bag write none 6.2 MB frames vs write(2)", "BM_BagWriteNone",
            "BM_PlainWrite", "MB/s", true, 0.8});
  addRatio({"bag write lz4 vs write(2)", "BM_BagWriteLz4", "BM_PlainWrite",
            "MB/s", true, 0.0});
  addRatio({"bag write zstd vs write(2)", "BM_BagWriteZstd", "BM_PlainWrite",
            "MB/s", true, 0.0});
  addRatio({"bag read none vs pread(2) of the file", "BM_BagReadNone", "BM_PlainRead",
            "MB/s", true, 0.0});
  addRatio({"bag read zstd vs pread(2) of the file", "BM_BagReadZstd", "BM_PlainRead",
            "MB/s", true, 0.0});
  int rc = modelcap::bench::runAndReport(n, args.data(), "modelcap bag (MCAP) throughput");
  for (const char* f : {"bench_plain.bin", "bench_none.mcap", "bench_lz4.mcap", "bench_zstd.mcap",
                        "bench_read_none.mcap", "bench_read_lz4.mcap", "bench_read_zstd.mcap"}) {
    std::error_code ec;
    std::filesystem::remove(benchPath(f), ec);
  }
  return rc;
}
