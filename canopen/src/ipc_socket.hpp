#pragma once
// Private to the ipc: transport: what the hub and its clients both need to know
// about the socket path (docs/ARCHITECTURE.md "How a frame travels", README "Bus URIs"). Not installed.

#include <sys/socket.h>
#include <sys/un.h>

#include <cstddef>
#include <string>

namespace canopen::ipc {

/// The largest packet either side reads; bigger than a canfd_frame (72 bytes)
/// so that an oversized packet is seen as such, not silently cut to 72.
inline constexpr std::size_t kReadBufferSize = 128;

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

}  // namespace canopen::ipc
