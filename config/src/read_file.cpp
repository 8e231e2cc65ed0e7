#include "config/read_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

namespace config {

namespace {

std::string size_text(std::size_t bytes) {
  if (bytes >= (std::size_t{1} << 20) && bytes % (std::size_t{1} << 20) == 0)
    return fmt::format("{} MiB", bytes >> 20);
  return fmt::format("{} bytes", bytes);
}

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "is a directory";
  if (S_ISFIFO(mode)) return "is a FIFO, not a regular file";
  if (S_ISCHR(mode)) return "is a character device, not a regular file";
  if (S_ISBLK(mode)) return "is a block device, not a regular file";
  if (S_ISSOCK(mode)) return "is a socket, not a regular file";
  return "is not a regular file";
}

struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

bool read_regular_file(const std::filesystem::path& file, std::size_t max_bytes, std::string& contents,
                       std::string& why) {
  contents.clear();
  // O_NONBLOCK: opening a FIFO with no writer would wait for one.
  const Fd f{::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC)};
  if (f.fd < 0) {
    const int error = errno;
    struct stat st {};
    if (::stat(file.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) {
      why = kind_of(st.st_mode);
    } else {
      why = fmt::format("cannot be read: {}", std::strerror(error));
    }
    return false;
  }
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) {
    why = fmt::format("cannot be read: {}", std::strerror(errno));
    return false;
  }
  if (!S_ISREG(st.st_mode)) {
    why = kind_of(st.st_mode);
    return false;
  }
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size > max_bytes) {
    why = fmt::format("is larger than {} ({} bytes)", size_text(max_bytes), size);
    return false;
  }
  // Read one byte more than the limit allows: a file that grew is refused, not cut.
  contents.resize(max_bytes + 1);
  std::size_t have = 0;
  while (have < contents.size()) {
    const ssize_t n = ::read(f.fd, contents.data() + have, contents.size() - have);
    if (n < 0) {
      if (errno == EINTR) continue;
      why = fmt::format("cannot be read: {}", std::strerror(errno));
      contents.clear();
      return false;
    }
    if (n == 0) break;
    have += static_cast<std::size_t>(n);
  }
  if (have > max_bytes) {
    why = fmt::format("grew while it was read (beyond {})", size_text(max_bytes));
    contents.clear();
    return false;
  }
  contents.resize(have);
  return true;
}

}  // namespace config
