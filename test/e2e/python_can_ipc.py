"""python-can against the ipc: hub through the ds402ipc interface (python/ds402_can).

Run by python_can_ipc.sh with DS402_IPC_DIR set and a hub serving ipc:py, a
`ds402-can dump ipc:py -L` writing dump.log, and the package on sys.path with its
entry point registered (pip install --target). Checks: the entry point is found
by name; classic, extended, remote and FD frames go both ways byte for byte; a
receive timeout returns None in time; a Notifier delivers through fileno(); a
missing hub and a bad channel raise CanInitializationError with what to do;
the per-user default folder; a folder others may write to and (as root) a hub
run by another user are refused, as the C++ client refuses them.
"""

import os
import socket
import stat
import sys
import time

import can

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)


def same(a, b):
    return (a.arbitration_id == b.arbitration_id and a.is_extended_id == b.is_extended_id
            and a.is_remote_frame == b.is_remote_frame and a.is_fd == b.is_fd
            and a.bitrate_switch == b.bitrate_switch and a.dlc == b.dlc
            and bytes(a.data) == bytes(b.data))


def check_access():
    from ds402_can import socket_path
    work = os.environ["DS402_IPC_DIR"]
    saved = {k: os.environ.pop(k, None) for k in ("DS402_IPC_DIR", "XDG_RUNTIME_DIR")}
    try:
        check(socket_path("ipc:x") == f"/tmp/ds402-ipc-{os.geteuid()}/x.sock",
              "the default folder is /tmp/ds402-ipc-<uid> without DS402_IPC_DIR and XDG_RUNTIME_DIR")
        os.environ["XDG_RUNTIME_DIR"] = work  # mkdtemp: this user's, 0700
        check(socket_path("ipc:x") == f"{work}/ds402-ipc/x.sock", "$XDG_RUNTIME_DIR/ds402-ipc")
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

    opened = os.path.join(work, "open")
    os.mkdir(opened)
    os.chmod(opened, 0o777)
    try:
        can.Bus(interface="ds402ipc", channel=f"ipc:{opened}/x.sock")
        check(False, "a bus in a folder of mode 0777 opened")
    except can.CanInitializationError as e:
        check("refusing the socket folder" in str(e) and "0777" in str(e),
              f"a folder others may write to is refused and named: {e}")

    if os.geteuid() != 0:
        print("skipped the impostor check: switching a child to uid 65534 needs root")
        return
    path = os.path.join(work, "impostor.sock")
    ready_r, ready_w = os.pipe()
    hold_r, hold_w = os.pipe()
    child = os.fork()
    if child == 0:
        os.close(ready_r)
        os.close(hold_w)
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        listener.bind(path)  # as root, in root's folder; then it listens as another user
        os.setgid(65534)
        os.setuid(65534)
        listener.listen(4)
        os.write(ready_w, b"y")
        os.read(hold_r, 1)
        os._exit(0)
    os.close(ready_w)
    os.close(hold_r)
    os.read(ready_r, 1)
    try:
        can.Bus(interface="ds402ipc", channel=f"ipc:{path}")
        check(False, "a hub run by uid 65534 was accepted")
    except can.CanInitializationError as e:
        check("refusing the hub" in str(e) and "uid 65534" in str(e),
              f"an impostor hub is refused, its user named: {e}")
    finally:
        os.close(hold_w)
        os.waitpid(child, 0)


def main():
    check("ds402ipc" in can.interfaces.VALID_INTERFACES, "the can.interface entry point ds402ipc")
    frames = [
        can.Message(arbitration_id=0x000, data=[0x01, 0x05], is_extended_id=False),
        can.Message(arbitration_id=0x12345678, data=[0x01, 0x02], is_extended_id=True),
        can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=4, is_extended_id=False),
        can.Message(arbitration_id=0x123, data=bytes(range(12)), is_fd=True, bitrate_switch=True,
                    is_extended_id=False),
    ]
    a = can.Bus(interface="ds402ipc", channel="ipc:py")
    b = can.Bus(interface="ds402ipc", channel="ipc:py")
    try:
        # The hub never echoes: what a sends, b receives, in order.
        for f in frames:
            a.send(f)
        for f in frames:
            got = b.recv(timeout=5)
            check(got is not None and same(got, f), f"b received {f} as {got}")
            check(got is None or got.channel == "ipcpy", f"channel of {got} is candump's ipcpy")
        check(a.recv(timeout=0) is None, "no echo to the sender")

        # Receive with timeout: nothing pending, returns None after about the timeout.
        start = time.monotonic()
        check(b.recv(timeout=0.2) is None, "recv(timeout=0.2) on a quiet bus is None")
        waited = time.monotonic() - start
        check(0.19 <= waited < 2.0, f"recv(timeout=0.2) waited {waited:.3f} s")

        # A Notifier (thread, with fileno) and a BufferedReader.
        reader = can.BufferedReader()
        notifier = can.Notifier(b, [reader], timeout=0.1)
        b_frame = can.Message(arbitration_id=0x701, data=[0x05], is_extended_id=False)
        a.send(b_frame)
        got = reader.get_message(timeout=5)
        check(got is not None and same(got, b_frame), f"the Notifier delivered {got}")
        notifier.stop()
        check(b.fileno() >= 0, "fileno() for can.Notifier's asyncio path")

        # b -> a too.
        back = can.Message(arbitration_id=0x581, data=[0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00],
                           is_extended_id=False)
        b.send(back)
        got = a.recv(timeout=5)
        check(got is not None and same(got, back), f"a received {got}")

        # A frame no bus carries is refused with a clear error, nothing sent.
        try:
            a.send(can.Message(arbitration_id=0x800, data=[1], is_extended_id=False))
            check(False, "a 12-bit standard id was sent")
        except can.CanOperationError as e:
            check("does not fit 11 bits" in str(e), f"bad id error says why: {e}")
    finally:
        a.shutdown()
        b.shutdown()

    # No hub: a clear error that says how to start one.
    try:
        can.Bus(interface="ds402ipc", channel="ipc:nobody")
        check(False, "a bus without a hub opened")
    except can.CanInitializationError as e:
        check("ds402-can hub ipc:nobody" in str(e) and "no such socket" in str(e),
              f"missing hub error says what to do: {e}")
    try:
        can.Bus(interface="ds402ipc", channel="ipc:../etc")
        check(False, "a channel with '/' opened")
    except can.CanInitializationError as e:
        check("contains '/'" in str(e) or "starts with '.'" in str(e), f"bad channel error: {e}")
    configs = can.detect_available_configs(interfaces=["ds402ipc"])
    check({"interface": "ds402ipc", "channel": "ipc:py"} in configs,
          f"detect_available_configs lists the hub's socket: {configs}")
    expected = os.path.join(os.environ["DS402_IPC_DIR"], "x.sock")
    from ds402_can import socket_path
    check(socket_path("ipc:x") == expected, "ipc:NAME follows DS402_IPC_DIR")
    check(socket_path("ipc:/tmp/a.sock") == "/tmp/a.sock", "ipc:/absolute/path.sock")
    check_access()

    print("python-can ds402ipc: " + ("all checks passed" if not FAILURES else f"{len(FAILURES)} checks failed"))
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())
