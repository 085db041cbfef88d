# modelcap_bag: MCAP writer, readers and recovery, implemented from the MCAP specification.
modelcap_library(NAME modelcap_bag
  SOURCES src/buffer.cpp src/crc32.cpp src/records.cpp src/io.cpp src/compression.cpp src/writer.cpp
          src/reader.cpp src/recover.cpp
  DEPS modelcap_core
  PRIVATE_DEPS zstd::libzstd_shared PkgConfig::LZ4)
