#pragma once
// What the benchmarks of the real programs share: start one as a child
// process (its output to files in a folder of the benchmark's), wait for a
// condition with a bound, read its memory from /proc, stop it.
//
// A benchmark harness, not a test: it may poll with short sleeps.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

extern char** environ;  // NOLINT: POSIX; the child gets the benchmark's environment

namespace bench {

/// Polls `done` every 5 ms until it holds (true) or `limit` has passed (false).
inline bool wait_until(const std::function<bool()>& done, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (!done()) {
    if (std::chrono::steady_clock::now() >= deadline) {
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

/// The whole text of a file ("" when it cannot be read).
inline std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// A field of /proc/PID/status in KiB ("VmRSS", "VmHWM"); nullopt when the
/// process or the field is not there.
inline std::optional<double> proc_status_kib(pid_t pid, const std::string& field) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) {
      return std::stod(line.substr(field.size() + 1));  // "  12345 kB"
    }
  }
  return std::nullopt;
}

/// CPU time a process has used, every thread (utime + stime of
/// /proc/PID/stat, fields 14 and 15), s; resolution one clock tick
/// (1 / sysconf(_SC_CLK_TCK), 10 ms on Debian). Empty if unreadable.
inline std::optional<double> proc_cpu_seconds(pid_t pid) {
  const std::string text = read_text("/proc/" + std::to_string(pid) + "/stat");
  // Field 2 (the command) is in parentheses and may hold spaces: count from the last ')'.
  const auto close = text.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream fields(text.substr(close + 1));
  std::string field;
  long long ticks = 0;
  int found = 0;
  for (int i = 3; i <= 15 && fields >> field; ++i) {
    if (i == 14 || i == 15) {
      ticks += std::atoll(field.c_str());
      ++found;
    }
  }
  if (found != 2) return std::nullopt;
  return static_cast<double>(ticks) / static_cast<double>(::sysconf(_SC_CLK_TCK));
}

/// A program run as a child process with stdout and stderr to files; on
/// destruction it is sent SIGTERM and reaped (SIGKILL after 5 s).
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, const std::string& out_path, const std::string& err_path)
      : err_path_(err_path) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
    std::vector<char*> args;
    for (const std::string& a : argv) {
      args.push_back(const_cast<char*>(a.c_str()));  // posix_spawn's signature; not written to
    }
    args.push_back(nullptr);
    const int error = ::posix_spawn(&pid_, args[0], &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (error != 0) {
      throw std::system_error(error, std::generic_category(), "cannot start " + argv[0]);
    }
  }
  ~ChildProcess() {
    if (running()) {
      ::kill(pid_, SIGTERM);
      if (!wait_exit(std::chrono::seconds(5))) {
        ::kill(pid_, SIGKILL);
        wait_exit(std::chrono::seconds(5));
      }
    }
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  bool running() const { return !status_.has_value(); }
  /// The exit status (WEXITSTATUS, or 128 + the signal) once it has ended.
  std::optional<int> exit_status() const { return status_; }
  /// Its stderr so far (to look for a log line, or to quote in an error).
  std::string err() const { return read_text(err_path_); }

  /// Waits at most `limit` for the process to end; true when it has.
  bool wait_exit(std::chrono::milliseconds limit) {
    return wait_until([this] { return poll_exit(); }, limit);
  }

 private:
  bool poll_exit() {
    if (status_) {
      return true;
    }
    int raw = 0;
    const pid_t r = ::waitpid(pid_, &raw, WNOHANG);
    if (r == pid_) {
      status_ = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
    } else if (r < 0) {
      status_ = -1;  // not ours any more
    }
    return status_.has_value();
  }

  pid_t pid_ = -1;
  std::string err_path_;
  std::optional<int> status_;
};

}  // namespace bench
