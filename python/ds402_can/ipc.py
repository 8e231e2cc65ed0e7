"""The ipc: bus as a python-can interface.

The wire contract (the project's README, "The userspace bus"): the hub listens on
an AF_UNIX SOCK_SEQPACKET socket; each packet is exactly one Linux
``struct can_frame`` (16 bytes) or ``struct canfd_frame`` (72 bytes) as laid out
in <linux/can.h>, in the host's byte order. The hub delivers every frame to
every other client in one order and never echoes a frame to its sender.

Socket path rules, the same as the C++ side (canopen/src/bus_uri.cpp):
``ipc:NAME`` is ``${DS402_IPC_DIR:-/tmp/ds402-ipc}/NAME.sock`` (NAME: letters,
digits, '_', '-', '.', not starting with '.', at most 64 characters);
``ipc:/absolute/path.sock`` names the socket directly. A Unix socket path holds
at most 107 bytes.
"""

import glob
import os
import select
import socket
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

_DEFAULT_DIR = "/tmp/ds402-ipc"
_MAX_NAME = 64
_MAX_SOCKET_PATH = 107  # sizeof(sockaddr_un::sun_path) - 1
_FORMS = (
    "use ipc:NAME (the socket ${DS402_IPC_DIR:-/tmp/ds402-ipc}/NAME.sock; NAME is letters, "
    "digits, '_', '-', '.', not starting with '.') or ipc:/absolute/path.sock"
)


def ipc_directory() -> str:
    """The folder of ipc:NAME sockets: $DS402_IPC_DIR if set and not empty."""
    directory = os.environ.get("DS402_IPC_DIR") or _DEFAULT_DIR
    while len(directory) > 1 and directory.endswith("/"):
        directory = directory[:-1]
    return directory


def _bad(channel: str, what: str) -> ValueError:
    return ValueError(f"bad ds402ipc channel {channel!r}: {what}; {_FORMS}")


def socket_path(channel: str) -> str:
    """The socket path of an ipc: channel ("ipc:NAME", "ipc:/path.sock", or a bare NAME).

    Raises ValueError saying what is wrong with the channel.
    """
    if not isinstance(channel, str) or not channel:
        raise _bad(str(channel), "the channel is empty")
    rest = channel[4:] if channel.startswith("ipc:") else channel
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
            self._path = socket_path(channel)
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
        self._closed_by_hub = False
        self.channel_info = f"ds402 ipc: hub at {self._path}"
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    def fileno(self) -> int:
        """Polls readable when a frame (or the hub's hang-up) waits; for can.Notifier."""
        return self._socket.fileno()

    def _recv_internal(self, timeout: Optional[float]) -> Tuple[Optional[can.Message], bool]:
        if self._closed_by_hub:
            raise can.CanOperationError(f"the hub at {self._path} went away")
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
                packet = self._socket.recv(CANFD_MTU)
            except OSError as e:
                raise can.CanOperationError(f"receive on {self._path} failed: {e.strerror}") from None
            if not packet:  # SOCK_SEQPACKET: a zero-length read is the hub's hang-up
                self._closed_by_hub = True
                raise can.CanOperationError(
                    f"the hub at {self._path} went away; start it again and reconnect")
            msg = decode(packet, time.time(), self._name)
            if msg is not None:
                return msg, False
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
