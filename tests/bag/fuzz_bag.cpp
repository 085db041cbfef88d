// libFuzzer target over every reader and recover(). Build with clang:
//   cmake -S . -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DMODELCAP_FUZZ=ON
//   cmake --build build-fuzz --target fuzz_bag
//   build-fuzz/tests/fuzz_bag -max_total_time=600 -max_len=8192 corpus_dir seed_dir
// Seeds: bags/*.mcap and MODELCAP_CONFORMANCE_DUMP=dir test_bag_conformance (README, Bags).
#include <cstddef>
#include <cstdint>

#include "check_bytes.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  int r = modelcap::bag::testing::exerciseReaders(
      std::string_view(reinterpret_cast<const char*>(data), size));
  if (r < 0) __builtin_trap();
  return 0;
}
