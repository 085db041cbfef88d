// Byte sinks (where a writer puts a file) and byte sources (where a reader takes one from).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "modelcap/core/status.hpp"

namespace modelcap::bag {

// Append-only destination. Bytes handed to write() reach the OS (or the buffer) in order;
// flush() makes them visible to other processes (a crash after flush() keeps them).
class ByteSink {
 public:
  virtual ~ByteSink() = default;
  virtual Status write(const void* data, size_t size) = 0;
  virtual Status flush() = 0;
  // Flushes and asks the storage to keep what was written (a file: fdatasync).
  virtual Status sync() { return flush(); }
  virtual Status close() = 0;
};

// A file opened with O_CREAT|O_TRUNC. Small writes are gathered in a 256 KiB buffer, large
// ones go straight to write(2). The destructor closes the file (ignoring errors).
class FileSink : public ByteSink {
 public:
  static Result<std::unique_ptr<FileSink>> open(const std::string& path);
  ~FileSink() override;
  Status write(const void* data, size_t size) override;
  Status flush() override;
  Status sync() override;
  Status close() override;

 private:
  FileSink(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  Status writeAll(const char* p, size_t n);
  int fd_;
  std::string path_;
  std::string buffer_;
};

// Collects the bytes in memory (tests, network transfer): in its own string, or appended to
// `target` when given (which must outlive the sink; handy when a writer owns the sink).
class MemorySink : public ByteSink {
 public:
  explicit MemorySink(std::string* target = nullptr) : target_(target ? target : &bytes_) {}
  Status write(const void* data, size_t size) override {
    target_->append(static_cast<const char*>(data), size);
    return Status::ok();
  }
  Status flush() override { return Status::ok(); }
  Status close() override { return Status::ok(); }
  const std::string& bytes() const { return *target_; }

 private:
  std::string bytes_;
  std::string* target_;
};

// Random-access, read-only bytes of known size.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  virtual uint64_t size() const = 0;
  // Reads exactly `size` bytes at `offset` or fails (kDataLoss) without touching more.
  virtual Status read(uint64_t offset, size_t size, void* dst) const = 0;
};

// A file read with pread(2); the size is fixed at open time.
class FileSource : public ByteSource {
 public:
  static Result<std::unique_ptr<FileSource>> open(const std::string& path);
  ~FileSource() override;
  uint64_t size() const override { return size_; }
  Status read(uint64_t offset, size_t size, void* dst) const override;

 private:
  FileSource(int fd, uint64_t size, std::string path)
      : fd_(fd), size_(size), path_(std::move(path)) {}
  int fd_;
  uint64_t size_;
  std::string path_;
};

// Bytes already in memory; the view must outlive the source.
class MemorySource : public ByteSource {
 public:
  explicit MemorySource(std::string_view bytes) : bytes_(bytes) {}
  uint64_t size() const override { return bytes_.size(); }
  Status read(uint64_t offset, size_t size, void* dst) const override;

 private:
  std::string_view bytes_;
};

}  // namespace modelcap::bag
