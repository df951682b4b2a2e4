"""A navigation client on pyigtl's codec, run by tests/interop/run.sh against
`needle-twin serve`: the ProstateBRP sequence in OpenIGTLink header version 2
(with the metadata 3D Slicer 5 writes) or version 1, every answer read
strictly in order and checked for its header version, metadata and CRC.

    python3 brp_v2.py HOST PORT 2|1

The reference library Debian ships (1.11) speaks header version 1 only, so
version 2 is checked with pyigtl's packing and unpacking. pyigtl has no
STATUS message nor GET_ queries: both are added here as MessageBase
subclasses, packed and unpacked by pyigtl's own header and metadata code.
Exit 0 when every check passed.
"""

import math
import socket
import struct
import sys

from pyigtl import messages as M
from pyigtl.messages import CRC64

failures = 0


def check(ok, what):
    global failures
    print(("PASS " if ok else "FAIL ") + what)
    if not ok:
        failures += 1


class StatusMessage(M.MessageBase):
    """STATUS: u16 code, i64 subcode, char[20] error name, NUL-terminated string."""

    def __init__(self, code=1, error_name="", status="", timestamp=None, device_name=None):
        super().__init__(timestamp=timestamp, device_name=device_name)
        self._message_type = "STATUS"
        self.code, self.subcode, self.error_name, self.status = code, 0, error_name, status
        self._valid_message = True

    def _pack_content(self):
        head = struct.pack("> H q 20s", self.code, self.subcode, self.error_name.encode())
        return head + self.status.encode() + b"\0"

    def _unpack_content(self, content):
        self.code, self.subcode, name = struct.unpack("> H q 20s", content[:30])
        self.error_name = name.rstrip(b"\0").decode()
        self.status = content[30:].split(b"\0", 1)[0].decode()


class QueryMessage(M.MessageBase):
    """A GET_ query: the header alone (and in version 2 its extended header)."""

    def __init__(self, message_type="GET_STATUS", device_name=None):
        super().__init__(device_name=device_name)
        self._message_type = message_type
        self._valid_message = True


M.message_type_to_class_constructor["STATUS"] = StatusMessage

# The robot's true registration (assets/scenario.toml): Rz(90) Ry(15), t = (2, -45, -80) mm.
C, S = math.cos(math.radians(15)), math.sin(math.radians(15))
CALIBRATION = [[0, -1, 0, 2], [C, 0, S, -45], [-S, 0, C, -80], [0, 0, 0, 1]]
CENTRE_ROBOT = (50.0, 0.0, 64.142)


def ras(p):
    return [sum(CALIBRATION[i][j] * p[j] for j in range(3)) + CALIBRATION[i][3] for i in range(3)]


class Client:
    def __init__(self, host, port, version):
        self.sock = socket.create_connection((host, port), timeout=30)
        self.version = version
        self.next_id = 1

    def send(self, m, **metadata):
        m.header_version = self.version
        if self.version == 2:
            m.message_id = self.next_id
            self.next_id += 1
            m.metadata = metadata
        self.sock.sendall(m.pack())

    def exactly(self, n):
        out = b""
        while len(out) < n:
            chunk = self.sock.recv(n - len(out))
            if not chunk:
                raise EOFError("the robot closed the connection")
            out += chunk
        return out

    def receive(self, timeout=30.0):
        """The next message, or None when nothing comes within `timeout`."""
        self.sock.settimeout(timeout)
        try:
            header = self.exactly(M.MessageBase.IGTL_HEADER_SIZE)
        except socket.timeout:
            return None
        fields = M.MessageBase.parse_header(header)
        body = self.exactly(fields["body_size"])
        crc = struct.unpack("> Q", header[50:58])[0]
        check(crc == CRC64(body), f"{fields['message_type']} {fields['device_name']}: CRC matches")
        m = M.MessageBase.create_message(fields["message_type"])
        check(m is not None, f"{fields['message_type']} is a type pyigtl reads")
        m.unpack(fields, body)
        check(
            m.header_version == self.version,
            f"{describe(m)} answered in header version {m.header_version} (sent {self.version})",
        )
        if self.version == 2:
            want = {
                "STRING": {"MRMLNodeName": "Text", "Status": "OK"},
                "TRANSFORM": {"MRMLNodeName": "LinearTransform", "TransformStatus": "OK"},
                "STATUS": {},
            }[m.message_type]
            check(m.metadata == want, f"{describe(m)}: metadata {m.metadata}")
        return m

    def expect(self, step, want, streamed=False):
        """Reads `want` (description prefixes) strictly in order; with
        `streamed`, CURRENT_POSITIONs may come before the last."""
        positions = []
        for k, w in enumerate(want):
            m = self.receive()
            while streamed and k == len(want) - 1 and m is not None and m.device_name == "CURRENT_POSITION":
                positions.append(m)
                m = self.receive()
            got = describe(m) if m is not None else "(nothing)"
            check(got.startswith(w), f"{step}: expected '{w}', got '{got}'")
        return positions

    def quiet(self, step, seconds=0.3):
        m = self.receive(timeout=seconds)
        check(m is None, f"{step}: nothing more" + (f", got '{describe(m)}'" if m else ""))

    def command(self, cid, phase, status=None, tail=()):
        self.send(M.StringMessage(phase, device_name=f"CMD_{cid}"), MRMLNodeName="Text", Status="OK")
        want = [f"STRING ACK_{cid} {phase}", f"STATUS CURRENT_STATUS 1 {phase}"]
        if status is not None:
            want.append(f"STATUS {phase} {status}")
        self.expect(phase, want + list(tail))


def describe(m):
    if m.message_type == "STATUS":
        return f"STATUS {m.device_name} {m.code} {m.error_name}"
    if m.message_type == "STRING":
        return f"STRING {m.device_name} {m.string}"
    return f"{m.message_type} {m.device_name}"


def transform(device, rows):
    import numpy as np

    return M.TransformMessage(np.array(rows, dtype=float), device_name=device)


def main(host, port, version):
    c = Client(host, port, version)
    if version == 2:
        # What Slicer sends first to say it speaks version 2: no answer.
        c.send(StatusMessage(device_name=""), dummy="dummy")
    c.command("0001", "START_UP", "1")
    c.quiet("START_UP (homing is silent)")
    c.command("0002", "CALIBRATION")
    c.send(transform("CLB_0002", CALIBRATION), MRMLNodeName="LinearTransform", TransformStatus="OK")
    c.expect("CALIBRATION transform", ["TRANSFORM ACK_0002", "STATUS CALIBRATION 1"])
    c.command("0003", "TARGETING", "1")
    goal = ras(CENTRE_ROBOT)
    rows = [[1, 0, 0, goal[0]], [0, 1, 0, goal[1]], [0, 0, 1, goal[2]], [0, 0, 0, 1]]
    c.send(transform("TGT_0003", rows), MRMLNodeName="LinearTransform", TransformStatus="OK")
    c.expect("TARGETING target", ["TRANSFORM ACK_0003", "STATUS TARGET 1", "TRANSFORM TARGET"])
    c.send(M.StringMessage("MOVE_TO_TARGET", device_name="CMD_0004"), MRMLNodeName="Text", Status="OK")
    c.expect("MOVE_TO_TARGET", ["STRING ACK_0004 MOVE_TO_TARGET", "STATUS CURRENT_STATUS 1 MOVE_TO_TARGET"])
    positions = c.expect("MOVE_TO_TARGET", ["STATUS MOVE_TO_TARGET 1"], streamed=True)
    last = c.receive()
    check(last is not None and last.device_name == "CURRENT_POSITION", "MOVE_TO_TARGET: a last CURRENT_POSITION")
    c.quiet("MOVE_TO_TARGET")
    d = math.dist([last.matrix[i][3] for i in range(3)], goal)
    check(d < 0.05 and len(positions) >= 2, f"reported tip {d:.4f} mm from the target, {len(positions)} streamed")
    c.send(QueryMessage("GET_TRANS", "CURRENT_POSITION"))
    polled = c.receive()
    check(
        polled is not None and describe(polled) == "TRANSFORM CURRENT_POSITION"
        and math.dist([polled.matrix[i][3] for i in range(3)], [last.matrix[i][3] for i in range(3)]) <= 1e-6,
        "GET_TRANS answers the last position",
    )
    c.send(QueryMessage("GET_STATUS", "CURRENT_STATUS"))
    c.expect("GET_STATUS", ["STATUS CURRENT_STATUS 1 MOVE_TO_TARGET"])
    c.command("0005", "STOP", "1")
    c.quiet("STOP")
    print(f"header version {version}: {failures} failure(s)")
    return 0 if failures == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3])))
