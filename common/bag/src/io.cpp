#include "modelcap/bag/io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "modelcap/core/strings.hpp"

namespace modelcap::bag {
namespace {
constexpr size_t kSinkBuffer = 256 * 1024;
}

Result<std::unique_ptr<FileSink>> FileSink::open(const std::string& path) {
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return invalidArgument(str("cannot create '", path, "': ", std::strerror(errno)));
  return std::unique_ptr<FileSink>(new FileSink(fd, path));
}

FileSink::~FileSink() {
  if (fd_ >= 0) {
    (void)flush();
    ::close(fd_);
  }
}

Status FileSink::writeAll(const char* p, size_t n) {
  while (n > 0) {
    ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return dataLoss(str("write to '", path_, "' failed: ", std::strerror(errno)));
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
  return Status::ok();
}

Status FileSink::write(const void* data, size_t size) {
  if (fd_ < 0) return failedPrecondition(str("'", path_, "' is closed"));
  const char* p = static_cast<const char*>(data);
  if (buffer_.size() + size <= kSinkBuffer) {
    buffer_.append(p, size);
    return Status::ok();
  }
  MC_RETURN_IF_ERROR(flush());
  if (size >= kSinkBuffer / 2) return writeAll(p, size);
  buffer_.append(p, size);
  return Status::ok();
}

Status FileSink::flush() {
  if (buffer_.empty()) return Status::ok();
  Status s = writeAll(buffer_.data(), buffer_.size());
  buffer_.clear();
  return s;
}

Status FileSink::sync() {
  MC_RETURN_IF_ERROR(flush());
  if (fd_ >= 0 && ::fdatasync(fd_) != 0)
    return internalError(str(path_, ": fdatasync: ", std::strerror(errno)));
  return Status::ok();
}

Status FileSink::close() {
  if (fd_ < 0) return Status::ok();
  Status s = flush();
  if (::close(fd_) != 0 && s.isOk()) {
    s = dataLoss(str("close of '", path_, "' failed: ", std::strerror(errno)));
  }
  fd_ = -1;
  return s;
}

Result<std::unique_ptr<FileSource>> FileSource::open(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return notFound(str("cannot open '", path, "': ", std::strerror(errno)));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return invalidArgument(str("'", path, "' is not a regular file"));
  }
  return std::unique_ptr<FileSource>(new FileSource(fd, static_cast<uint64_t>(st.st_size), path));
}

FileSource::~FileSource() {
  ::close(fd_);
}

Status FileSource::read(uint64_t offset, size_t size, void* dst) const {
  if (offset > size_ || size > size_ - offset) {
    return dataLoss(str("read of ", size, " bytes at offset ", offset, " is beyond the end of '",
                        path_, "' (", size_, " bytes)"));
  }
  char* p = static_cast<char*>(dst);
  while (size > 0) {
    ssize_t r = ::pread(fd_, p, size, static_cast<off_t>(offset));
    if (r < 0) {
      if (errno == EINTR) continue;
      return dataLoss(
          str("read of '", path_, "' at offset ", offset, " failed: ", std::strerror(errno)));
    }
    if (r == 0) return dataLoss(str("'", path_, "' shrank while reading at offset ", offset));
    p += r;
    size -= static_cast<size_t>(r);
    offset += static_cast<uint64_t>(r);
  }
  return Status::ok();
}

Status MemorySource::read(uint64_t offset, size_t size, void* dst) const {
  if (offset > bytes_.size() || size > bytes_.size() - offset) {
    return dataLoss(str("read of ", size, " bytes at offset ", offset,
                        " is beyond the end of the data (", bytes_.size(), " bytes)"));
  }
  if (size > 0) std::memcpy(dst, bytes_.data() + offset, size);
  return Status::ok();
}

}  // namespace modelcap::bag
