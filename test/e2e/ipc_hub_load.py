#!/usr/bin/env python3
"""Loads an ipc: hub the way issue 20's reproduction did, with the standard library only.

  ipc_hub_load.py idle SOCKET COUNT HUB_PID MAX_RSS_MB
      connects COUNT clients that never read or write, sends 100 frames through
      the hub from one more, waits until the last idle client's socket holds
      them (so the hub has accepted every client), then reads the hub's VmRSS
      and VmHWM from /proc/HUB_PID/status; fails when VmRSS >= MAX_RSS_MB.
  ipc_hub_load.py churn SOCKET SECONDS BATCH
      for SECONDS, connects BATCH sockets and closes them, again and again
      (refused or not), while it measures how long frames take through the
      hub between two clients of its own (one every 2 ms); prints both.

Every wait is bounded; nothing sleeps to wait for a condition.
"""

import os
import resource
import select
import socket
import struct
import sys
import time

CAN_MTU = 16
CAN_EFF_FLAG = 0x80000000
# The probe's frames: extended identifiers no CANopen node or master uses
# (CiA 301's predefined connection set is all 11-bit), so the drives and the
# master ignore them.
PROBE_ID = CAN_EFF_FLAG | 0x1ABCDE00
HELLO_ID = CAN_EFF_FLAG | 0x1ABCDEFF
REFUSAL = b"ds402-ipc refused ("


def frame(can_id: int, payload: bytes) -> bytes:
    """One struct can_frame: can_id, len, pad, res0, len8_dlc, data[8]."""
    return struct.pack("=IBBBB", can_id, len(payload), 0, 0, 0) + payload.ljust(8, b"\0")


def connect(path: str) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    s.connect(path)
    return s


def status_kb(pid: int, key: str) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {key} in /proc/{pid}/status")


def raise_open_files(needed: int) -> None:
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < needed:
        if hard != resource.RLIM_INFINITY and hard < needed:
            sys.exit(f"FAIL: {needed} descriptors needed, the hard limit is {hard}")
        resource.setrlimit(resource.RLIMIT_NOFILE, (needed, hard))


def idle(path: str, count: int, hub_pid: int, max_rss_mb: float) -> int:
    raise_open_files(count + 64)
    before = status_kb(hub_pid, "VmRSS")
    clients = [connect(path) for _ in range(count)]
    sender = connect(path)
    frames = 100
    for n in range(frames):
        sender.send(frame(PROBE_ID, bytes([n])))
    last = clients[-1]
    got = 0
    deadline = time.monotonic() + 30
    # The last idle client has every frame in its socket: the hub accepted it
    # (and so every one before it) before it forwarded them.
    while got < frames:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([last], [], [], remaining)[0]:
            print(f"FAIL: the last of {count} idle clients got {got} of {frames} frames")
            return 1
        packet = last.recv(512)
        if len(packet) != CAN_MTU:
            print(f"FAIL: the last idle client got {packet[:120]!r}, not a frame")
            return 1
        got += 1
    rss = status_kb(hub_pid, "VmRSS")
    hwm = status_kb(hub_pid, "VmHWM")
    print(f"hub with {count} idle clients: VmRSS {rss / 1024:.1f} MB (before the clients "
          f"{before / 1024:.1f} MB), VmHWM {hwm / 1024:.1f} MB")
    for c in clients:
        c.close()
    sender.close()
    if rss >= max_rss_mb * 1024:
        print(f"FAIL: VmRSS {rss / 1024:.1f} MB is not under {max_rss_mb} MB")
        return 1
    return 0


def churn_loop(path: str, seconds: float, batch: int) -> None:
    """The child: connect `batch`, give the hub 100 ms to serve or refuse each
    (a refused one gets the hub's refusal, a served one the bus's frames),
    close them all, again until the time is up."""
    raise_open_files(batch + 64)
    end = time.monotonic() + seconds
    connects = refused = unqueued = 0
    while time.monotonic() < end:
        opened = []
        for _ in range(batch):
            s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
            s.setblocking(False)
            try:
                s.connect(path)
                opened.append(s)
                connects += 1
            except (BlockingIOError, ConnectionRefusedError, FileNotFoundError):
                s.close()
                unqueued += 1  # the listen backlog was full
        pending = list(opened)
        until = time.monotonic() + 0.1
        while pending and time.monotonic() < until:
            readable, _, _ = select.select(pending, [], [], max(0.0, until - time.monotonic()))
            for s in readable:
                try:
                    if s.recv(512).startswith(REFUSAL):
                        refused += 1
                except OSError:
                    pass
                pending.remove(s)
        for s in opened:
            s.close()
    print(f"churn: {connects} connections opened and closed in {seconds:g} s, {refused} of them "
          f"refused by the hub, {unqueued} not queued (listen backlog full)", flush=True)


def churn(path: str, seconds: float, batch: int) -> int:
    a = connect(path)
    b = connect(path)
    # b's hello reaches a: both accepted before the churn starts.
    b.send(frame(HELLO_ID, b"\x01"))
    if not select.select([a], [], [], 10)[0]:
        print("FAIL: the hub forwarded nothing within 10 s")
        return 1
    a.recv(512)
    child = os.fork()
    if child == 0:
        try:
            a.close()
            b.close()
            churn_loop(path, seconds, batch)
        finally:
            os._exit(0)
    latencies = []
    lost = 0
    end = time.monotonic() + seconds
    n = 0
    while time.monotonic() < end:
        sent = time.monotonic()
        a.send(frame(PROBE_ID, struct.pack("=I", n)))
        got = None
        while got != n:
            remaining = sent + 10 - time.monotonic()
            if remaining <= 0 or not select.select([b], [], [], remaining)[0]:
                break
            packet = b.recv(512)
            if len(packet) == CAN_MTU and struct.unpack_from("=I", packet)[0] == PROBE_ID:
                got = struct.unpack_from("=I", packet, 8)[0]
        if got == n:
            latencies.append(time.monotonic() - sent)
        else:
            lost += 1
        n += 1
        pause = sent + 0.002 - time.monotonic()
        if pause > 0:
            select.select([], [], [], pause)  # the pace of a 2 ms cycle, not a wait for the hub
    os.waitpid(child, 0)
    latencies.sort()
    if not latencies:
        print(f"FAIL: no frame went through the hub during the churn ({lost} lost)")
        return 1
    p99 = latencies[min(len(latencies) - 1, int(len(latencies) * 0.99))]
    print(f"forwarding during the churn: {len(latencies)} frames, median "
          f"{latencies[len(latencies) // 2] * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms, max "
          f"{latencies[-1] * 1e3:.2f} ms, {lost} not forwarded within 10 s")
    return 0 if lost == 0 else 1


def main() -> int:
    mode = sys.argv[1] if len(sys.argv) > 1 else ""
    if mode == "idle" and len(sys.argv) == 6:
        return idle(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]))
    if mode == "churn" and len(sys.argv) == 5:
        return churn(sys.argv[2], float(sys.argv[3]), int(sys.argv[4]))
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
