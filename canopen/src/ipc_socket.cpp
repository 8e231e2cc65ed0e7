#include "ipc_socket.hpp"

#include <grp.h>
#include <pwd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include <fmt/format.h>

#include "canopen/bus.hpp"

namespace canopen {

namespace {

constexpr std::string_view kDirEnv = "DS402_IPC_DIR";

std::string strip_trailing_slashes(std::string dir) {
  // "/tmp/x/" and "/tmp/x" name the same folder; keep the join with "/NAME.sock" clean.
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  return dir;
}

const char* non_empty_env(const char* name) {
  const char* value = std::getenv(name);
  return (value != nullptr && *value != '\0') ? value : nullptr;
}

// XDG Base Directory specification: $XDG_RUNTIME_DIR "MUST be owned by the
// user, and he MUST be the only one having read and write access to it. Its
// Unix access mode MUST be 0700." Anything else is not used.
bool usable_runtime_dir(const char* dir) {
  if (dir == nullptr || dir[0] != '/') return false;
  struct stat st {};
  return ::stat(dir, &st) == 0 && S_ISDIR(st.st_mode) && st.st_uid == ::geteuid() &&
         (st.st_mode & 077) == 0;
}

}  // namespace

std::string ipc_directory() {
  if (const char* env = non_empty_env(kDirEnv.data())) return strip_trailing_slashes(env);
  if (const char* runtime = non_empty_env("XDG_RUNTIME_DIR"); usable_runtime_dir(runtime)) {
    return strip_trailing_slashes(runtime) + "/ds402-ipc";
  }
  return fmt::format("/tmp/ds402-ipc-{}", ::geteuid());
}

std::string ipc_directory_origin() {
  if (non_empty_env(kDirEnv.data()) != nullptr) return std::string(kDirEnv);
  if (usable_runtime_dir(non_empty_env("XDG_RUNTIME_DIR"))) return "XDG_RUNTIME_DIR";
  return "the default";
}

namespace ipc {

sockaddr_un socket_address(const std::string& path) {
  if (path.empty()) {
    throw std::system_error(
        make_error_code(BusErrc::InvalidUri),
        "the ipc: socket path is empty (use ipc:NAME or ipc:/absolute/path.sock)");
  }
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if (path.size() >= sizeof address.sun_path) {
    throw std::system_error(
        std::make_error_code(std::errc::filename_too_long),
        fmt::format("ipc: socket path '{}' is {} bytes long; a Unix socket path holds at most {}: "
                    "set DS402_IPC_DIR to a shorter folder",
                    path, path.size(), sizeof address.sun_path - 1));
  }
  std::memcpy(address.sun_path, path.data(), path.size());
  return address;
}

socklen_t address_length(const sockaddr_un& address) {
  return static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + std::strlen(address.sun_path) +
                                1);
}

std::string uri_of(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path p = fs::path(path).lexically_normal();
  const fs::path dir = fs::path(ipc_directory()).lexically_normal();
  if (p.extension() == ".sock" && p.parent_path() == dir) return "ipc:" + p.stem().string();
  return "ipc:" + path;
}

int probe(const std::string& path) noexcept {
  sockaddr_un address{};
  try {
    address = socket_address(path);
  } catch (...) {
    return ENAMETOOLONG;
  }
  const int fd = ::socket(AF_UNIX, SOCK_SEQPACKET | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) return errno;
  int result = 0;
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&address), address_length(address)) != 0) {
    // EAGAIN: the hub's backlog is full, so something does listen there.
    result = (errno == EAGAIN) ? 0 : errno;
  }
  ::close(fd);
  return result;
}

std::string describe_uid(uid_t uid) {
  passwd pw{};
  passwd* found = nullptr;
  std::vector<char> buffer(4096);
  if (::getpwuid_r(uid, &pw, buffer.data(), buffer.size(), &found) == 0 && found != nullptr) {
    return fmt::format("uid {} ({})", uid, found->pw_name);
  }
  return fmt::format("uid {}", uid);
}

PeerPolicy PeerPolicy::resolve(const IpcAccess& access) {
  PeerPolicy policy;
  policy.self_ = ::geteuid();
  if (access.group.empty()) return policy;
  std::vector<char> buffer(16384);
  struct ::group gr {};
  struct ::group* found = nullptr;
  const int error = ::getgrnam_r(access.group.c_str(), &gr, buffer.data(), buffer.size(), &found);
  if (error != 0 || found == nullptr) {
    throw std::invalid_argument(fmt::format(
        "ipc: ?group={}: there is no such group{}; name an existing group in the bus URI "
        "(ipc:NAME?group=GROUP), or leave ?group= out to keep the bus to your own user",
        access.group, error != 0 ? fmt::format(" ({})", std::strerror(error)) : std::string()));
  }
  policy.group_ = found->gr_gid;
  policy.group_name_ = access.group;
  for (char** member = found->gr_mem; member != nullptr && *member != nullptr; ++member) {
    passwd pw{};
    passwd* user = nullptr;
    std::vector<char> pw_buffer(4096);
    if (::getpwnam_r(*member, &pw, pw_buffer.data(), pw_buffer.size(), &user) == 0 &&
        user != nullptr) {
      policy.members_.push_back(user->pw_uid);
    }
  }
  return policy;
}

bool PeerPolicy::allows(uid_t uid, gid_t gid) const {
  if (uid == self_) return true;
  if (!group_) return false;
  return gid == *group_ || std::find(members_.begin(), members_.end(), uid) != members_.end();
}

bool PeerPolicy::allows_owner(uid_t uid) const {
  return uid == self_ || (group_ && std::find(members_.begin(), members_.end(), uid) != members_.end());
}

std::string PeerPolicy::describe() const {
  if (!group_) return "the user " + describe_uid(self_);
  return fmt::format("the user {} and the group {} (gid {})", describe_uid(self_), group_name_,
                     *group_);
}

void check_folder(const std::string& dir, const PeerPolicy& policy) {
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0) return;  // missing: bind/connect say so themselves
  if (!S_ISDIR(st.st_mode)) {
    throw std::system_error(
        make_error_code(BusErrc::UnsafeFolder),
        fmt::format("ipc: the socket folder {} is not a folder; set DS402_IPC_DIR to a folder of "
                    "yours (mode 0700), or remove the file",
                    dir));
  }
  const unsigned mode = st.st_mode & 07777;
  // /tmp and the like: root's, sticky, so no one can rename or remove the
  // socket of another user in it (path_resolution(7), "sticky bit").
  if (st.st_uid == 0 && (st.st_mode & S_ISVTX) != 0) return;
  if (!policy.allows_owner(st.st_uid)) {
    throw std::system_error(
        make_error_code(BusErrc::UnsafeFolder),
        fmt::format("ipc: refusing the socket folder {}: it belongs to {}, not to {}; whoever "
                    "owns it can replace the bus's socket. Remove it (the hub creates its own, "
                    "mode 0700) or set DS402_IPC_DIR to a folder of yours",
                    dir, describe_uid(st.st_uid), policy.describe()));
  }
  const bool group_ok = policy.group() && st.st_gid == *policy.group();
  const unsigned writable = mode & (group_ok ? 0002u : 0022u);
  if (writable != 0) {
    throw std::system_error(
        make_error_code(BusErrc::UnsafeFolder),
        fmt::format("ipc: refusing the socket folder {}: its mode is {:04o}, writable by {}, so "
                    "another user could replace the bus's socket; `chmod go-w {}` (the hub "
                    "creates its folder with mode 0700), or set DS402_IPC_DIR to a folder of "
                    "yours",
                    dir, mode,
                    (writable & 0020u) != 0 && (writable & 0002u) != 0 ? "its group and others"
                    : (writable & 0020u) != 0                            ? "its group"
                                                                         : "others",
                    dir));
  }
}

std::optional<ucred> peer_credentials(int fd) noexcept {
  ucred cred{};
  socklen_t len = sizeof cred;
  if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0 || len != sizeof cred) {
    return std::nullopt;
  }
  return cred;
}

namespace {
constexpr std::string_view kRefusalPrefix = "ds402-ipc refused (";
constexpr std::string_view kind_word(Refusal kind) { return kind == Refusal::Full ? "full" : "peer"; }
}  // namespace

std::string refusal_packet(Refusal kind, std::string_view text) {
  std::string packet = fmt::format("{}{}): {}", kRefusalPrefix, kind_word(kind), text);
  if (packet.size() > kReadBufferSize) packet.resize(kReadBufferSize);
  // Never the size of a frame: a client must not take it for one.
  while (packet.size() == 16 || packet.size() == 72) packet += ' ';
  return packet;
}

std::optional<ParsedRefusal> parse_refusal(std::span<const std::uint8_t> packet) {
  const std::string_view text(reinterpret_cast<const char*>(packet.data()), packet.size());
  if (!text.starts_with(kRefusalPrefix)) return std::nullopt;
  const std::string_view rest = text.substr(kRefusalPrefix.size());
  for (const Refusal kind : {Refusal::Full, Refusal::Peer}) {
    const std::string word = std::string(kind_word(kind)) + ")";
    if (rest.starts_with(word)) return ParsedRefusal{kind, std::string(text)};
  }
  return std::nullopt;
}

}  // namespace ipc
}  // namespace canopen
