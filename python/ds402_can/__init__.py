"""python-can interface ``ds402ipc`` for the ds402 project's userspace CAN bus.

``can.Bus(interface="ds402ipc", channel="ipc:NAME")`` attaches to the hub that
``ds402-can hub ipc:NAME`` or ``ds402-drive-emulator --bus ipc:NAME`` serves.
"""

from .ipc import Ds402IpcBus, socket_path

__all__ = ["Ds402IpcBus", "socket_path"]
