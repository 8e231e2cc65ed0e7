#pragma once
// What the ipc: tests share: a scratch folder, a scoped environment variable,
// bounded waits on a client's descriptor. Nothing sleeps: every wait is a
// poll() with a bound far above what any needs.

#include <poll.h>
#include <stdlib.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <system_error>

#include <catch2/catch.hpp>

#include "canopen/ipc_bus.hpp"

namespace test_support {

inline constexpr int kIpcWaitMs = 10'000;

/// A fresh folder (mkdtemp: this user's, mode 0700), removed with everything in it.
class TempDir {
 public:
  TempDir() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "ds402-ipc-test-XXXXXX").string();
    REQUIRE(::mkdtemp(pattern.data()) != nullptr);
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// Sets an environment variable for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (old_) {
      ::setenv(name_, old_->c_str(), 1);
    } else {
      ::unsetenv(name_);
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

inline bool wait_for(int fd, short events) {
  pollfd p{fd, events, 0};
  return ::poll(&p, 1, kIpcWaitMs) > 0;
}

/// The next frame, waiting for it; nullopt on timeout or hang-up.
inline std::optional<canopen::RxFrame> receive_one(canopen::IpcBus& bus) {
  for (;;) {
    if (auto rx = bus.receive()) return rx;
    if (bus.error() || !wait_for(bus.fd(), POLLIN)) return std::nullopt;
  }
}

}  // namespace test_support
