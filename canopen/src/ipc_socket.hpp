#pragma once
// Private to the ipc: transport: what the hub and its clients both need to know
// about the socket path, its folder and the peer at the other end
// (docs/ARCHITECTURE.md "How a frame travels" and "Who may use an ipc: bus",
// README "Bus URIs"). Not installed.

#include <sys/socket.h>
#include <sys/types.h>
#include <sys/un.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/ipc_access.hpp"

namespace canopen::ipc {

/// The largest packet either side reads: bigger than a canfd_frame (72 bytes)
/// so that an oversized packet is seen as such, not silently cut to 72, and
/// big enough for a refusal (below).
inline constexpr std::size_t kReadBufferSize = 512;

/// The sockaddr_un for `path`. Throws std::system_error (ENAMETOOLONG, naming
/// the path and the limit) when the path does not fit sun_path, or
/// (BusErrc::InvalidUri) when it is empty.
sockaddr_un socket_address(const std::string& path);

/// The length to pass to bind()/connect() for `address`.
socklen_t address_length(const sockaddr_un& address);

/// How the user names this socket on a command line: `ipc:NAME` when the path
/// is NAME.sock in ipc_directory(), else `ipc:/the/path.sock`.
std::string uri_of(const std::string& path);

/// Tries to connect to `path` and hangs up at once. Returns 0 when a hub
/// accepted (or queued) the connection, else the errno of the failed connect
/// (ENOENT: no file, ECONNREFUSED: a socket file nobody listens on, ...).
int probe(const std::string& path) noexcept;

/// "uid 1000 (alice)", or "uid 1000" for a uid without a passwd entry.
std::string describe_uid(uid_t uid);

/// Who may be at the other end of a connection (IpcAccess resolved once: a
/// hub checks every client it accepts, so nothing here reads /etc/group again).
class PeerPolicy {
 public:
  /// This process's effective uid, and the group of `access` if it names one.
  /// Throws std::invalid_argument for a group that does not exist (its message
  /// says where the name came from: ipc:NAME?group=GROUP).
  static PeerPolicy resolve(const IpcAccess& access);

  /// Whether a peer with these credentials (SO_PEERCRED) may share the bus.
  bool allows(uid_t uid, gid_t gid) const;
  /// Whether a folder owned by `uid` (group `gid`) may hold the socket.
  bool allows_owner(uid_t uid) const;
  uid_t self() const { return self_; }
  const std::optional<gid_t>& group() const { return group_; }
  const std::string& group_name() const { return group_name_; }
  /// "the user uid 0 (root)" or "the user uid 0 (root) and group robots".
  std::string describe() const;

 private:
  uid_t self_ = 0;
  std::optional<gid_t> group_;
  std::string group_name_;
  std::vector<uid_t> members_;  // users the group lists by name (gr_mem)
};

/// Throws std::system_error (BusErrc::UnsafeFolder) unless `dir` is a folder
/// only allowed users can change: owned by this user (or an allowed one), not
/// writable by others, nor by its group unless that is the policy's group; a
/// sticky folder owned by root (/tmp) is accepted as well. A folder that does
/// not exist passes (connect or bind fails on it with its own error). The
/// message names the folder, what was found and what to do.
void check_folder(const std::string& dir, const PeerPolicy& policy);

/// The credentials of the peer of a connected socket; nullopt if the kernel
/// does not say.
std::optional<ucred> peer_credentials(int fd) noexcept;

/// A hub that will not serve a client tells it why in one packet that is not a
/// frame (a client that knows only frames discards it for its size) and hangs
/// up. The packet is UTF-8 text: "ds402-ipc refused (KIND): TEXT", KIND "full"
/// (the hub serves its client limit) or "peer" (the client's user may not use
/// this bus); never 16 or 72 bytes long.
enum class Refusal { Full, Peer };
std::string refusal_packet(Refusal kind, std::string_view text);
struct ParsedRefusal {
  Refusal kind;
  std::string text;  ///< the whole packet as text
};
std::optional<ParsedRefusal> parse_refusal(std::span<const std::uint8_t> packet);

}  // namespace canopen::ipc
