"""Every object of the emulator's EDS against what a freshly reset drive answers.

Usage: eds_matches_drive.py EDS NODE CHANNEL
Run by eds_matches_drive.sh against ds402-drive-emulator on the ipc: bus, with
python-can and the ds402ipc interface on sys.path. Resets NODE (NMT reset node,
CiA 301 §7.2.8.3.1), waits for its boot-up, then uploads every sub-object of the
EDS by SDO (CiA 301 §7.2.4.3: expedited and segmented upload) and compares the
bytes with the EDS's DefaultValue encoded in the entry's DataType.

Compared: every readable entry whose AccessType is const, rw, rwr or rww.
Not compared, by access type: ro entries (the device writes them: statusword,
actual position, error register, ... their value after a reset is what the
device measured, not a default) and wo entries (not readable).
"""

import configparser
import struct
import sys
import time

import can

SDO_TIMEOUT = 2.0
# CiA 301 data types (Table 44) -> struct format; strings and domains are bytes.
FORMATS = {0x0001: "<B", 0x0002: "<b", 0x0003: "<h", 0x0004: "<i", 0x0005: "<B", 0x0006: "<H",
           0x0007: "<I", 0x0008: "<f", 0x0011: "<d", 0x0015: "<q", 0x001B: "<Q"}
INT_SIZES = {0x0010: (3, True), 0x0012: (5, True), 0x0013: (6, True), 0x0014: (7, True),
             0x0016: (3, False), 0x0018: (5, False), 0x0019: (6, False), 0x001A: (7, False)}
COMPARED = {"const", "rw", "rwr", "rww"}


class SdoAbort(Exception):
    pass


def expected_bytes(data_type, text, node):
    text = text.strip()
    if data_type == 0x0009:  # VISIBLE_STRING
        return text.encode("ascii")
    if data_type in (0x000A, 0x000B, 0x000F):  # OCTET_STRING, UNICODE_STRING, DOMAIN: hex
        return bytes.fromhex(text)
    if text.upper().startswith("$NODEID"):
        value = node + int(text[len("$NODEID"):].lstrip("+"), 0)
    elif data_type in (0x0008, 0x0011):
        return struct.pack(FORMATS[data_type], float(text))
    else:
        value = int(text, 0)
    if data_type in FORMATS:
        return struct.pack(FORMATS[data_type], value)
    size, signed = INT_SIZES[data_type]
    return value.to_bytes(size, "little", signed=signed)


def wait_for(bus, cob_id, deadline):
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return None
        msg = bus.recv(timeout=remaining)
        if msg is not None and msg.arbitration_id == cob_id and not msg.is_extended_id:
            return msg


def upload(bus, node, index, sub):
    request = 0x600 + node
    response = 0x580 + node

    def exchange(data):
        bus.send(can.Message(arbitration_id=request, data=data, is_extended_id=False))
        msg = wait_for(bus, response, time.monotonic() + SDO_TIMEOUT)
        if msg is None:
            raise TimeoutError(f"no SDO response for 0x{index:04X}:{sub:02X}")
        if msg.data[0] == 0x80:
            raise SdoAbort(f"0x{struct.unpack_from('<I', msg.data, 4)[0]:08X}")
        return msg.data

    d = exchange([0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0])
    scs = d[0] >> 5
    if scs != 2 or d[1] != index & 0xFF or d[2] != index >> 8 or d[3] != sub:
        raise ValueError(f"unexpected initiate upload response {bytes(d).hex()}")
    if d[0] & 0x02:  # expedited
        unused = (d[0] >> 2) & 3 if d[0] & 0x01 else 0
        return bytes(d[4:8 - unused])
    size = struct.unpack_from("<I", d, 4)[0] if d[0] & 0x01 else None
    out = b""
    toggle = 0
    while True:
        s = exchange([0x60 | (toggle << 4), 0, 0, 0, 0, 0, 0, 0])
        if (s[0] >> 5) != 0 or ((s[0] >> 4) & 1) != toggle:
            raise ValueError(f"unexpected upload segment {bytes(s).hex()}")
        unused = (s[0] >> 1) & 7
        out += bytes(s[1:8 - unused])
        if s[0] & 0x01:
            break
        toggle ^= 1
    if size is not None and len(out) != size:
        raise ValueError(f"segmented upload gave {len(out)} bytes, initiate said {size}")
    return out


def entries(eds):
    """(index, sub, section) for every sub-object of the EDS's object lists."""
    for list_name in ("MandatoryObjects", "OptionalObjects", "ManufacturerObjects"):
        if not eds.has_section(list_name):
            continue
        for key, value in eds.items(list_name):
            if key == "SupportedObjects":
                continue
            index = int(value, 0)
            name = f"{index:04X}"
            if eds.has_option(name, "SubNumber") or eds.get(name, "ObjectType", fallback="0x7") != "0x7":
                for section in eds.sections():
                    if section.upper().startswith(name + "SUB"):
                        yield index, int(section[len(name) + 3:], 16), section
            else:
                yield index, 0, name


def main():
    eds_path, node, channel = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    eds = configparser.ConfigParser(interpolation=None, strict=False)
    eds.optionxform = str
    eds.read(eds_path)

    failures = []
    # The issue's own cases, before any SDO: the PDO defaults are the power-on values.
    for section, want in (("1A00sub0", 2), ("1600sub0", 2), ("1800sub5", 100), ("1A01sub2", 0x60640020)):
        got = int(eds.get(section, "DefaultValue", fallback="-1"), 0)
        if got != want:
            failures.append(f"{section} DefaultValue {got}, a fresh drive has {want}")

    bus = can.Bus(interface="ds402ipc", channel=channel,
                  can_filters=[{"can_id": 0x580 + node, "can_mask": 0x7FF},
                               {"can_id": 0x700 + node, "can_mask": 0x7FF}])
    compared = skipped = 0
    try:
        # NMT reset node, then the boot-up (0x700 + node, one byte 0x00).
        bus.send(can.Message(arbitration_id=0x000, data=[0x81, node], is_extended_id=False))
        boot = wait_for(bus, 0x700 + node, time.monotonic() + 10)
        if boot is None or bytes(boot.data) != b"\x00":
            print(f"FAIL: node {node} did not boot up after NMT reset node", file=sys.stderr)
            return 1
        for index, sub, section in entries(eds):
            access = eds.get(section, "AccessType").lower()
            if access not in COMPARED or not eds.has_option(section, "DefaultValue"):
                skipped += 1
                continue
            data_type = int(eds.get(section, "DataType"), 0)
            want = expected_bytes(data_type, eds.get(section, "DefaultValue"), node)
            try:
                got = upload(bus, node, index, sub)
            except (SdoAbort, TimeoutError, ValueError) as e:
                failures.append(f"0x{index:04X}:{sub:02X} {eds.get(section, 'ParameterName')}: {e}")
                continue
            compared += 1
            if got != want:
                failures.append(f"0x{index:04X}:{sub:02X} {eds.get(section, 'ParameterName')}: "
                                f"EDS DefaultValue {eds.get(section, 'DefaultValue')} ({want.hex()}), "
                                f"the drive answers {got.hex()}")
    finally:
        bus.shutdown()
    for f in failures:
        print(f"FAIL: {f}", file=sys.stderr)
    print(f"EDS of node {node}: {compared} entries compared by SDO, {skipped} not compared "
          f"(access ro / wo), {len(failures)} differ")
    return 1 if failures or compared == 0 else 0


if __name__ == "__main__":
    sys.exit(main())
