"""The ipc: bus as a python-can interface.

The wire contract (the project's README, "The userspace bus"): the hub listens on
an AF_UNIX SOCK_SEQPACKET socket; each packet is exactly one Linux
``struct can_frame`` (16 bytes) or ``struct canfd_frame`` (72 bytes) as laid out
in <linux/can.h>, in the host's byte order. The hub delivers every frame to
every other client in one order and never echoes a frame to its sender.

Socket path rules, the same as the C++ side (canopen/src/bus_uri.cpp,
canopen/include/canopen/ipc_access.hpp): ``ipc:NAME`` is ``NAME.sock`` in the
ipc folder (NAME: letters, digits, '_', '-', '.', not starting with '.', at most
64 characters): ``$DS402_IPC_DIR`` if set, else ``$XDG_RUNTIME_DIR/ds402-ipc``
when XDG_RUNTIME_DIR is a folder of this user's that nobody else may enter,
else ``/tmp/ds402-ipc-<uid>``. ``ipc:/absolute/path.sock`` names the socket
directly. A Unix socket path holds at most 107 bytes. ``?group=GROUP`` after
either shares the bus with the members of GROUP.

Who is at the other end, checked as the C++ client does: the socket's folder
must not be changeable by another user (owned by this user, not writable by
group or others; a sticky folder of root's such as /tmp is accepted), and the
hub must run as this user (SO_PEERCRED), or as a member of the ?group=.
"""

import glob
import grp
import os
import pwd
import select
import socket
import stat
import struct
import time
from typing import List, Optional, Tuple

import can

# <linux/can.h>
CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
CAN_SFF_MASK = 0x000007FF
CAN_EFF_MASK = 0x1FFFFFFF
CANFD_BRS = 0x01
CANFD_ESI = 0x02
CANFD_FDF = 0x04
CAN_MTU = 16  # sizeof(struct can_frame)
CANFD_MTU = 72  # sizeof(struct canfd_frame)
CAN_MAX_DLEN = 8
CANFD_MAX_DLEN = 64
CANFD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)

# can_id, len, (__pad | flags), __res0, (len8_dlc | __res1), data
_HEADER = struct.Struct("=IBBBB")

_MAX_NAME = 64
_MAX_GROUP = 32
_MAX_SOCKET_PATH = 107  # sizeof(sockaddr_un::sun_path) - 1
_FORMS = (
    "use ipc:NAME (the socket NAME.sock in $DS402_IPC_DIR, else $XDG_RUNTIME_DIR/ds402-ipc, else "
    "/tmp/ds402-ipc-<uid>; NAME is letters, digits, '_', '-', '.', not starting with '.') or "
    "ipc:/absolute/path.sock, either with ?group=GROUP to share the bus with a group"
)
# What a hub that will not serve a client sends before it hangs up (never 16 or 72 bytes).
_REFUSAL_PREFIX = b"ds402-ipc refused ("
_READ_SIZE = 512


def _strip(directory: str) -> str:
    while len(directory) > 1 and directory.endswith("/"):
        directory = directory[:-1]
    return directory


def _usable_runtime_dir(directory: Optional[str]) -> bool:
    """XDG Base Directory specification: the user's own, mode 0700."""
    if not directory or not directory.startswith("/"):
        return False
    try:
        st = os.stat(directory)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.geteuid() and (st.st_mode & 0o077) == 0


def ipc_directory() -> str:
    """The folder of ipc:NAME sockets, as the C++ side's canopen::ipc_directory()."""
    if os.environ.get("DS402_IPC_DIR"):
        return _strip(os.environ["DS402_IPC_DIR"])
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    if _usable_runtime_dir(runtime):
        return _strip(runtime) + "/ds402-ipc"
    return f"/tmp/ds402-ipc-{os.geteuid()}"


def _describe_uid(uid: int) -> str:
    try:
        return f"uid {uid} ({pwd.getpwuid(uid).pw_name})"
    except KeyError:
        return f"uid {uid}"


class _Policy:
    """Who may be at the other end: this user, or the members of one group."""

    def __init__(self, group: Optional[str]):
        self.uid = os.geteuid()
        self.group = group
        self.gid = None
        self.members = set()
        if group:
            try:
                entry = grp.getgrnam(group)
            except KeyError:
                raise ValueError(f"?group={group}: there is no such group; name an existing group, "
                                 "or leave ?group= out to keep the bus to your own user") from None
            self.gid = entry.gr_gid
            for name in entry.gr_mem:
                try:
                    self.members.add(pwd.getpwnam(name).pw_uid)
                except KeyError:
                    pass

    def allows(self, uid: int, gid: int) -> bool:
        return uid == self.uid or (self.gid is not None and (gid == self.gid or uid in self.members))

    def allows_owner(self, uid: int) -> bool:
        return uid == self.uid or uid in self.members

    def describe(self) -> str:
        if self.gid is None:
            return "the user " + _describe_uid(self.uid)
        return f"the user {_describe_uid(self.uid)} and the group {self.group} (gid {self.gid})"


def check_folder(directory: str, policy: _Policy) -> None:
    """Raises ValueError unless only allowed users can change `directory` (see the module doc)."""
    try:
        st = os.stat(directory)
    except OSError:
        return  # missing: connect() says so
    if not stat.S_ISDIR(st.st_mode):
        raise ValueError(f"the socket folder {directory} is not a folder")
    mode = st.st_mode & 0o7777
    if st.st_uid == 0 and st.st_mode & stat.S_ISVTX:
        return
    if not policy.allows_owner(st.st_uid):
        raise ValueError(f"refusing the socket folder {directory}: it belongs to "
                         f"{_describe_uid(st.st_uid)}, not to {policy.describe()}; whoever owns it "
                         "can replace the bus's socket. Remove it or set DS402_IPC_DIR to a folder "
                         "of yours")
    writable = mode & (0o002 if policy.gid is not None and st.st_gid == policy.gid else 0o022)
    if writable:
        raise ValueError(f"refusing the socket folder {directory}: its mode is {mode:04o}, "
                         "writable by others, so another user could replace the bus's socket; "
                         f"`chmod go-w {directory}`, or set DS402_IPC_DIR to a folder of yours")


def _bad(channel: str, what: str) -> ValueError:
    return ValueError(f"bad ds402ipc channel {channel!r}: {what}; {_FORMS}")


def socket_path(channel: str) -> str:
    """The socket path of an ipc: channel ("ipc:NAME", "ipc:/path.sock", or a bare NAME).

    Raises ValueError saying what is wrong with the channel.
    """
    return parse_channel(channel)[0]


def parse_channel(channel: str) -> Tuple[str, Optional[str]]:
    """The socket path and the ?group= (None without one) of an ipc: channel.

    Raises ValueError saying what is wrong with the channel.
    """
    if not isinstance(channel, str) or not channel:
        raise _bad(str(channel), "the channel is empty")
    rest = channel[4:] if channel.startswith("ipc:") else channel
    group = None
    if "?" in rest:
        rest, query = rest.split("?", 1)
        key, eq, group = query.partition("=")
        if key != "group" or not eq:
            raise _bad(channel, f"unknown option {query!r}; the one option is ?group=GROUP")
        if not group or len(group) > _MAX_GROUP or group.startswith("-") or not all(
                c.isascii() and (c.isalnum() or c in "_-.") for c in group):
            raise _bad(channel, f"group name {group!r} is not 1..{_MAX_GROUP} letters, digits, "
                                "'_', '-', '.' (not starting with '-')")
    return _path_of(channel, rest), group


def _path_of(channel: str, rest: str) -> str:
    if not rest:
        raise _bad(channel, "ipc: needs a NAME or an absolute socket path")
    if rest.startswith("/"):
        if "\0" in rest:
            raise _bad(channel, "the socket path contains a NUL byte")
        if rest.endswith("/"):
            raise _bad(channel, "the socket path names a directory; add the socket's file name")
        if len(rest.encode()) > _MAX_SOCKET_PATH:
            raise _bad(channel, f"the socket path is {len(rest.encode())} bytes; "
                                f"a Unix socket path holds at most {_MAX_SOCKET_PATH}")
        return rest
    if len(rest) > _MAX_NAME:
        raise _bad(channel, f"NAME is {len(rest)} characters; at most {_MAX_NAME}")
    if rest.startswith("."):
        raise _bad(channel, f"NAME {rest!r} starts with '.'")
    for c in rest:
        if not (c.isascii() and (c.isalnum() or c in "_-.")):
            raise _bad(channel, f"NAME {rest!r} contains {c!r}")
    path = f"{ipc_directory()}/{rest}.sock"
    if len(path.encode()) > _MAX_SOCKET_PATH:
        raise _bad(channel, f"the socket path {path!r} is longer than the {_MAX_SOCKET_PATH} bytes "
                            "a Unix socket path holds; set DS402_IPC_DIR to a shorter directory")
    return path


def interface_name(path: str) -> str:
    """The name candump / ds402-can print in the IFACE column: "ipc" + the socket's stem."""
    return "ipc" + os.path.splitext(os.path.basename(path))[0]


def encode(msg: can.Message) -> bytes:
    """One packet of the wire contract for msg. Raises ValueError for a frame no bus carries."""
    can_id = msg.arbitration_id
    if msg.is_extended_id:
        if not 0 <= can_id <= CAN_EFF_MASK:
            raise ValueError(f"extended id 0x{can_id:X} does not fit 29 bits")
        can_id |= CAN_EFF_FLAG
    elif not 0 <= can_id <= CAN_SFF_MASK:
        raise ValueError(f"standard id 0x{can_id:X} does not fit 11 bits "
                         "(set is_extended_id=True for a 29-bit id)")
    if msg.is_error_frame:
        can_id |= CAN_ERR_FLAG
    data = bytes(msg.data or b"")
    if msg.is_fd:
        if msg.is_remote_frame:
            raise ValueError("a CAN FD frame cannot be a remote frame")
        if len(data) not in CANFD_LENGTHS:
            raise ValueError(f"a CAN FD frame carries one of {CANFD_LENGTHS} bytes, not {len(data)}")
        flags = CANFD_FDF
        if msg.bitrate_switch:
            flags |= CANFD_BRS
        if msg.error_state_indicator:
            flags |= CANFD_ESI
        return _HEADER.pack(can_id, len(data), flags, 0, 0) + data.ljust(CANFD_MAX_DLEN, b"\0")
    if msg.is_remote_frame:
        can_id |= CAN_RTR_FLAG
        length = msg.dlc
        if not 0 <= length <= CAN_MAX_DLEN:
            raise ValueError(f"a remote frame requests 0..8 bytes, not {length}")
        data = b""
    else:
        length = len(data)
        if length > CAN_MAX_DLEN:
            raise ValueError(f"a classic frame carries at most 8 bytes, not {length} "
                             "(set is_fd=True for CAN FD)")
    return _HEADER.pack(can_id, length, 0, 0, 0) + data.ljust(CAN_MAX_DLEN, b"\0")


def decode(packet: bytes, timestamp: float, channel: str) -> Optional[can.Message]:
    """The message in one packet, or None for a packet that is neither size of the contract."""
    if len(packet) not in (CAN_MTU, CANFD_MTU):
        return None
    can_id, length, flags, _, _ = _HEADER.unpack_from(packet)
    is_fd = len(packet) == CANFD_MTU
    extended = bool(can_id & CAN_EFF_FLAG)
    remote = bool(can_id & CAN_RTR_FLAG) and not is_fd
    limit = CANFD_MAX_DLEN if is_fd else CAN_MAX_DLEN
    if length > limit:
        return None
    return can.Message(
        timestamp=timestamp,
        arbitration_id=can_id & (CAN_EFF_MASK if extended else CAN_SFF_MASK),
        is_extended_id=extended,
        is_remote_frame=remote,
        is_error_frame=bool(can_id & CAN_ERR_FLAG),
        is_fd=is_fd,
        bitrate_switch=is_fd and bool(flags & CANFD_BRS),
        error_state_indicator=is_fd and bool(flags & CANFD_ESI),
        dlc=length,
        data=b"" if remote else packet[8:8 + length],
        channel=channel,
        check=False,
    )


class Ds402IpcBus(can.BusABC):
    """A client of the ds402 ipc: hub.

    :param channel: "ipc:NAME", "ipc:/absolute/path.sock" or a bare NAME.
    :param fd: accepted for python-can's usual keyword; the hub always carries
        classic and FD frames, so both can be sent and received either way.
    :raises can.CanInitializationError: when the channel is malformed or no
        hub listens on its socket.
    """

    def __init__(self, channel: str = "ipc:ds402", can_filters=None, **kwargs):
        try:
            self._path, group = parse_channel(channel)
            policy = _Policy(group)
            check_folder(os.path.dirname(self._path) or "/", policy)
        except ValueError as e:
            raise can.CanInitializationError(str(e)) from None
        self._name = interface_name(self._path)
        self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._socket.connect(self._path)
        except (FileNotFoundError, ConnectionRefusedError) as e:
            self._socket.close()
            why = "no such socket" if isinstance(e, FileNotFoundError) else "stale socket, nobody listens"
            raise can.CanInitializationError(
                f"no ds402 ipc: hub at {self._path} ({why}); start one with "
                f"`ds402-can hub {channel}` or `ds402-drive-emulator --bus {channel}`") from None
        except OSError as e:
            self._socket.close()
            raise can.CanInitializationError(f"cannot connect to {self._path}: {e.strerror}") from None
        # Whoever called listen() on the path: the hub, or a process that took it over.
        pid, uid, gid = struct.unpack("3i", self._socket.getsockopt(
            socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i")))
        if not policy.allows(uid, gid):
            self._socket.close()
            raise can.CanInitializationError(
                f"refusing the hub at {self._path}: it runs as {_describe_uid(uid)} (pid {pid}), "
                f"and this bus is shared only with {policy.describe()}; another user may be "
                "impersonating the bus. Check who owns the socket and its folder, start your own "
                "hub, or share the bus with a group (ipc:NAME?group=GROUP)")
        self._closed_by_hub = False
        self._refusal = None
        self.channel_info = f"ds402 ipc: hub at {self._path}"
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    def fileno(self) -> int:
        """Polls readable when a frame (or the hub's hang-up) waits; for can.Notifier."""
        return self._socket.fileno()

    def _recv_internal(self, timeout: Optional[float]) -> Tuple[Optional[can.Message], bool]:
        if self._closed_by_hub:
            raise can.CanOperationError(self._refusal or f"the hub at {self._path} went away")
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                readable, _, _ = select.select([self._socket], [], [], remaining)
            except (OSError, ValueError) as e:
                raise can.CanOperationError(f"receive on {self._path} failed: {e}") from None
            if not readable:
                return None, False
            try:
                packet = self._socket.recv(_READ_SIZE)
            except OSError as e:
                raise can.CanOperationError(f"receive on {self._path} failed: {e.strerror}") from None
            if not packet:  # SOCK_SEQPACKET: a zero-length read is the hub's hang-up
                self._closed_by_hub = True
                raise can.CanOperationError(
                    f"the hub at {self._path} went away; start it again and reconnect")
            msg = decode(packet, time.time(), self._name)
            if msg is not None:
                return msg, False
            if packet.startswith(_REFUSAL_PREFIX):  # the hub's last word before it hangs up
                self._closed_by_hub = True
                self._refusal = packet.decode("utf-8", "replace")
                raise can.CanOperationError(self._refusal)
            # A packet of another size is not a frame of the contract: skip it.

    def send(self, msg: can.Message, timeout: Optional[float] = None) -> None:
        try:
            packet = encode(msg)
        except ValueError as e:
            raise can.CanOperationError(f"cannot send {msg}: {e}") from None
        try:
            _, writable, _ = select.select([], [self._socket], [], timeout)
        except (OSError, ValueError) as e:
            raise can.CanOperationError(f"send on {self._path} failed: {e}") from None
        if not writable:
            raise can.CanOperationError(f"send on {self._path} timed out after {timeout} s "
                                        "(the hub is not reading)")
        try:
            self._socket.send(packet)
        except OSError as e:
            raise can.CanOperationError(
                f"send on {self._path} failed: {e.strerror} (is the hub still running?)") from None

    def shutdown(self) -> None:
        super().shutdown()
        self._socket.close()

    @staticmethod
    def _detect_available_configs() -> List[dict]:
        """One config per socket in the ipc directory (ipc:NAME)."""
        names = sorted(glob.glob(os.path.join(ipc_directory(), "*.sock")))
        return [{"interface": "ds402ipc",
                 "channel": "ipc:" + os.path.splitext(os.path.basename(p))[0]} for p in names]
