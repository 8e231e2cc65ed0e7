"""python-can's own socketcand interface through `ds402-can socketcand`.

Usage: socketcand_bridge.py PORT BUS_NAME
Run by socketcand_bridge.sh with ds402-drive-emulator on ipc: and the bridge on
127.0.0.1:PORT. Checks: an SDO upload of 0x1000 (CiA 301 §7.2.4.3.3, expedited)
from node 1 through interface='socketcand' answers 0x00020192 (CiA 402 servo
drive); a second client sees what the first sends, the first does not get it
back; a raw TCP client is answered < error ... > for bad messages and keeps its
session.
"""

import socket
import sys
import time

import can

FAILURES = []


def check(cond, what):
    if not cond:
        FAILURES.append(what)
        print(f"FAIL: {what}", file=sys.stderr)


def recv_id(bus, cob_id, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
        if msg is not None and msg.arbitration_id == cob_id:
            return msg
    return None


def raw_session(port, bus_name):
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    buffer = b""

    def message():
        nonlocal buffer
        while b">" not in buffer:
            chunk = s.recv(4096)
            if not chunk:
                raise ConnectionError("the bridge closed the connection")
            buffer += chunk
        end = buffer.index(b">") + 1
        out, buffer = buffer[:end].decode().strip(), buffer[end:]
        return out

    check(message() == "< hi >", "raw client greeted < hi >")
    s.sendall(b"< rawmode >")
    reply = message()
    check(reply.startswith("< error open the bus first"), f"rawmode before open: {reply}")
    s.sendall(f"< open {bus_name} >".encode())
    check(message() == "< ok >", "raw client opened the bus")
    s.sendall(b"< send 601 3 1 2 >")
    reply = message()
    check(reply == "< error send length 3 but 2 data bytes follow >", f"bad send: {reply}")
    s.sendall(b"\x00\xff garbage")
    reply = message()
    check(reply == "< error expected a message in angle brackets >", f"garbage: {reply}")
    s.sendall(b"< echo >")
    check(message() == "< echo >", "the session goes on after errors")
    # A message that never ends: answered, then the client is dropped.
    s.sendall(b"< send " + b"1" * 400)
    reply = message()
    check(reply == "< error message longer than 256 bytes >", f"endless message: {reply}")
    try:
        closed = s.recv(16) == b""
    except ConnectionResetError:
        closed = True
    check(closed, "the bridge dropped the client of an endless message")
    s.close()


def main():
    port, bus_name = int(sys.argv[1]), sys.argv[2]
    a = can.Bus(interface="socketcand", channel=bus_name, host="127.0.0.1", port=port)
    b = can.Bus(interface="socketcand", channel=bus_name, host="127.0.0.1", port=port)
    try:
        # SDO upload 0x1000:00 from node 1.
        a.send(can.Message(arbitration_id=0x601, data=[0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0],
                           is_extended_id=False))
        reply = recv_id(a, 0x581)
        check(reply is not None, "node 1 answered the SDO upload of 0x1000")
        if reply is not None:
            check(bytes(reply.data) == bytes([0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00]),
                  f"0x1000 reads 0x00020192: {bytes(reply.data).hex()}")
        # The other client saw a's request (the bus order, no echo to a).
        seen = recv_id(b, 0x601)
        check(seen is not None and bytes(seen.data[:4]) == bytes([0x40, 0x00, 0x10, 0x00]),
              f"client b saw client a's request: {seen}")
        check(recv_id(b, 0x581) is not None, "client b saw node 1's answer")
        # b -> a: an NMT frame node 1 ignores (node 0x7F does not exist).
        b.send(can.Message(arbitration_id=0x000, data=[0x01, 0x7F], is_extended_id=False))
        got = recv_id(a, 0x000)
        check(got is not None and bytes(got.data) == b"\x01\x7f", f"client a saw b's frame: {got}")
    finally:
        a.shutdown()
        b.shutdown()
    raw_session(port, bus_name)
    print("socketcand: " + ("all checks passed" if not FAILURES else f"{len(FAILURES)} checks failed"))
    return 1 if FAILURES else 0


if __name__ == "__main__":
    sys.exit(main())
