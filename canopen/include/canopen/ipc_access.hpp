#pragma once
// Where the ipc: sockets live and who may share a bus (docs/ARCHITECTURE.md
// "Who may use an ipc: bus", README "Bus URIs").
//
// The folder. ipc:NAME is NAME.sock in ipc_directory(): $DS402_IPC_DIR when set,
// else $XDG_RUNTIME_DIR/ds402-ipc when XDG_RUNTIME_DIR names a usable folder
// (absolute, a folder of this user that nobody else can enter, as the XDG Base
// Directory specification requires of it), else /tmp/ds402-ipc-<uid>. Hub and
// clients refuse a socket folder that someone else could use to swap the
// socket: one not owned by this user, or writable by its group or by others
// (unless it is a sticky folder owned by root, such as /tmp itself, where nobody
// can rename or remove another user's file). The refusal is a std::system_error
// with BusErrc::UnsafeFolder whose message names the folder, the owner and mode
// found and what to do.
//
// The peer. Every client checks the credentials of the process that listens
// (SO_PEERCRED), and the hub those of every client it accepts: by default both
// must be the same user. IpcAccess::group (the URI's `?group=NAME`, parsed by
// BusUri) widens that to the members of one group: a peer whose uid is this
// user's, whose gid is the group's, or whose user is listed in the group.

#include <string>

namespace canopen {

/// Who may share an ipc: bus besides the user who runs the process.
struct IpcAccess {
  /// A group name (ipc:NAME?group=GROUP). Empty: the same user only. With a
  /// group, the hub makes its socket (and a folder it creates) accessible to
  /// the group, and a group-writable folder of that group is accepted.
  std::string group;

  bool operator==(const IpcAccess&) const = default;
};

/// The folder of the ipc:NAME sockets (see above), without a trailing slash.
/// It reads the environment; it neither creates nor checks the folder.
std::string ipc_directory();

/// Where ipc_directory() came from, for messages: "DS402_IPC_DIR",
/// "XDG_RUNTIME_DIR" or "the default".
std::string ipc_directory_origin();

}  // namespace canopen
