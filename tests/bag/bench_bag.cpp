// Bag throughput: writing 1920x1080x3 (6.2 MB) frames with no compression against a plain
// write(2) of the same bytes in the same run (target >= 0.8x), zstd and lz4 rows, reading.
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <unistd.h>

#include <filesystem>
#include <random>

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

void BM_PlainWrite(benchmark::State& state) {
  const std::string path = benchPath("bench_plain.bin");
  for (auto _ : state) {
    int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    for (int i = 0; i < kFramesPerFile; ++i) {
      if (::write(fd, frame().data(), kFrame) != static_cast<ssize_t>(kFrame)) state.SkipWithError("write");
    }
    ::close(fd);
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}

void writeBag(benchmark::State& state, Compression c, const char* name) {
  const std::string path = benchPath(name);
  for (auto _ : state) {
    WriterOptions o;
    o.compression = c;
    auto w = McapWriter::open(path, o).value();
    uint16_t ch = w->addProtobufTopic("/camera/front/image", "modelcap.msgs.Image", "fds").value();
    for (int i = 0; i < kFramesPerFile; ++i) {
      if (!w->write(ch, i, 1000 + i, 1000 + i, frame()).isOk()) state.SkipWithError("write");
    }
    if (!w->close().isOk()) state.SkipWithError("close");
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}

void BM_BagWriteNone(benchmark::State& s) { writeBag(s, Compression::kNone, "bench_none.mcap"); }
void BM_BagWriteLz4(benchmark::State& s) { writeBag(s, Compression::kLz4, "bench_lz4.mcap"); }
void BM_BagWriteZstd(benchmark::State& s) { writeBag(s, Compression::kZstd, "bench_zstd.mcap"); }

void readBag(benchmark::State& state, const char* name) {
  const std::string path = benchPath(name);
  for (auto _ : state) {
    auto r = McapReader::open(path);
    if (!r) {
      state.SkipWithError("open (run the write benchmarks first)");
      break;
    }
    size_t n = 0;
    if (!r.value()->forEach({}, [&](const MessageView& m) { return n += m.message.data.size(), true; }).isOk()) {
      state.SkipWithError("read");
    }
    benchmark::DoNotOptimize(n);
  }
  state.counters["MB/s"] = benchmark::Counter(double(kFrame) * kFramesPerFile / 1e6,
                                              benchmark::Counter::kIsIterationInvariantRate);
}
void BM_BagReadNone(benchmark::State& s) { readBag(s, "bench_none.mcap"); }
void BM_BagReadLz4(benchmark::State& s) { readBag(s, "bench_lz4.mcap"); }
void BM_BagReadZstd(benchmark::State& s) { readBag(s, "bench_zstd.mcap"); }

}  // namespace

BENCHMARK(BM_PlainWrite)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BagWriteNone)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BagWriteLz4)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BagWriteZstd)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BagReadNone)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BagReadLz4)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_BagReadZstd)->Unit(benchmark::kMillisecond)->UseRealTime();

int main(int argc, char** argv) {
  using modelcap::bench::addRatio;
  addRatio({"bag write none 6.2 MB frames vs write(2)", "BM_BagWriteNone",
            "BM_PlainWrite", "MB/s", true, 0.8});
  addRatio({"bag write lz4 vs write(2)", "BM_BagWriteLz4", "BM_PlainWrite",
            "MB/s", true, 0.0});
  addRatio({"bag write zstd vs write(2)", "BM_BagWriteZstd", "BM_PlainWrite",
            "MB/s", true, 0.0});
  addRatio({"bag read none vs write(2)", "BM_BagReadNone", "BM_PlainWrite",
            "MB/s", true, 0.0});
  return modelcap::bench::runAndReport(argc, argv, "modelcap bag (MCAP) throughput");
}
