"""A client of gyrod, the IMU gyro bias daemon, in the Python standard library.

gyrod serves bias-corrected angular rates on a Unix socket (protocol v1,
gyrod-protocol(7)). This module is the Python side of libgyrod-client:

    import gyrod
    with gyrod.Client() as c:                  # /run/gyrod/gyrod.sock
        c.wait_calibrated(timeout=30)
        for rec in c.watch(rate=10):
            if isinstance(rec, gyrod.Rate):
                print(rec.device, rec.gyro, rec.bias, rec.bias_sigma)

A Client is one connection and is not thread-safe. Errors raise GyrodError
subclasses; units are SI (rad/s, ns of CLOCK_MONOTONIC).
"""
import collections
import dataclasses
import json
import math
import select
import socket as _socket
import struct
import time
from typing import Dict, Iterator, List, Optional, Tuple, Union

try:
    from ._version import __version__  # written by the build: the project's version
except ImportError:  # the source tree, unbuilt
    __version__ = "unknown"

__all__ = [
    "__version__", "CONNECT_TIMEOUT_S", "DEFAULT_SOCKET", "PROTOCOL_VERSION", "Client", "Rate", "DeviceEvent", "DeviceInfo", "DeviceStatus",
    "DaemonStatus", "StoredCalibration", "Version", "GyrodError", "ConnectError", "Closed", "Timeout",
    "ProtocolError", "VersionMismatch", "Refused", "decode_binary_record", "BINARY_RECORD_SIZE", "BINARY_RECORD_V2_SIZE",
    "binary_record_size", "ClockOffsets",
    "CALIBRATED_STATES",
]

CONNECT_TIMEOUT_S = 15.0  # as the C++ SDK's kConnectTimeoutMs
DEFAULT_SOCKET = "/run/gyrod/gyrod.sock"
PROTOCOL_VERSION = 1
# The states of a calibrated device: moving and tracking follow calibrated.
CALIBRATED_STATES = frozenset({"calibrated", "moving", "tracking"})

# <gyrod/binary_record.h>: version 1 is 96 bytes, version 2 160; little-endian, no padding.
_BINARY = struct.Struct("<IHHIIQq3d3d3fI")
BINARY_RECORD_SIZE = _BINARY.size
_BINARY_V2 = struct.Struct("<IHHIIQq3d3d3fI3ff3d3d")
BINARY_RECORD_V2_SIZE = _BINARY_V2.size
_MAGIC_V2 = 0x32525947
_FLAG_ACCEL, _FLAG_TEMP = 1, 2
_MAGIC = 0x31525947  # "GYR1"
_STATE_CODES = ("prior", "waiting-still", "calibrating", "calibrated", "moving", "tracking")
assert BINARY_RECORD_SIZE == 96


class GyrodError(Exception):
    """Anything that went wrong talking to gyrod."""


class ConnectError(GyrodError):
    """No gyrod at the socket (errno says why: ENOENT, ECONNREFUSED, EACCES)."""

    def __init__(self, message: str, errno: int = 0):
        super().__init__(message)
        self.errno = errno


class Closed(GyrodError):
    """gyrod closed the connection."""


class Timeout(GyrodError):
    """No answer, or no state reached, in time."""


class ProtocolError(GyrodError):
    """A line or record that is not protocol v1."""


class VersionMismatch(GyrodError):
    """gyrod speaks another protocol version."""


class Refused(GyrodError):
    """gyrod answered with an ERROR line; str() is its message."""


Vec3 = Tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class Version:
    release: str  # gyrod's version, e.g. "0.2.0"
    proto: int


@dataclasses.dataclass(frozen=True)
class Rate:
    """One served sample (a RATE line or a binary record)."""
    device: str               # the device id (binary: looked up from its index)
    seq: int                  # per device; a jump means samples were lost
    t_ns: int                 # CLOCK_MONOTONIC, ns
    gyro: Vec3                # corrected angular rate, body frame, rad/s
    bias: Vec3                # the bias removed, rad/s
    bias_sigma: Vec3          # its 1-sigma, rad/s
    state: str                # prior, waiting-still, calibrating, calibrated, moving, tracking
    raw: Optional[Vec3] = None  # the uncorrected rate, with raw=True or binary version 2
    drops: int = 0            # records this client lost by reading too slowly
    # The whole IMU (JSON lines, binary version 2); None where the device has no such field.
    gyro_sigma: Optional[Vec3] = None  # 1-sigma of gyro as a measurement, rad/s (covariance diagonal = its square)
    accel: Optional[Vec3] = None       # specific force, the same body frame, m/s^2
    temp_c: Optional[float] = None     # sensor temperature, degC
    frame: Optional[str] = None        # the body frame's name (frame= of the source, else the device id)
    # t_ns on CLOCK_REALTIME and CLOCK_BOOTTIME, from the offsets gyrod last told (WATCH, CLOCK lines).
    realtime_ns: Optional[int] = None
    boottime_ns: Optional[int] = None


@dataclasses.dataclass(frozen=True)
class ClockOffsets:
    """What puts t_ns on the other clocks: realtime_ns = t_ns + realtime_offset_ns."""
    realtime_offset_ns: int
    boottime_offset_ns: int
    measured_t_ns: int = 0   # CLOCK_MONOTONIC when gyrod measured them
    uncertainty_ns: int = 0  # half gyrod's read window


@dataclasses.dataclass(frozen=True)
class DeviceEvent:
    """A device's data stopped (state no-data), flows again, or it was removed."""
    device: str
    state: str
    message: str


@dataclasses.dataclass(frozen=True)
class DeviceInfo:
    device: str
    source: str     # the source URI
    rate_hz: float
    index: int      # the binary record's device index
    frame: str = ""  # the body frame's name (frame= of the source, else the id)


@dataclasses.dataclass(frozen=True)
class DeviceStatus:
    device: str
    source: str
    state: str      # "no-data" while a device has none
    method: str
    rate_hz: float
    rate_measured_hz: float
    bias: Vec3
    bias_sigma: Vec3
    still: bool
    still_s: float
    samples: int
    gaps: int
    connected: bool
    last_error: str
    raw: dict = dataclasses.field(repr=False, compare=False, default_factory=dict)  # every field gyrod sent


@dataclasses.dataclass(frozen=True)
class DaemonStatus:
    uptime_s: float
    clients: int
    drops: int
    state_writes: int
    state_write_errors: int
    devices: List[DeviceStatus]
    raw: dict = dataclasses.field(repr=False, compare=False, default_factory=dict)


@dataclasses.dataclass(frozen=True)
class StoredCalibration:
    device: str
    file: str               # the state file in gyrod's state directory
    state: Optional[dict]   # the stored state (export form), None when none is
    message: str = ""


def _vec(value, default=(0.0, 0.0, 0.0)) -> Vec3:
    if isinstance(value, list) and len(value) == 3 and all(isinstance(v, (int, float)) for v in value):
        return (float(value[0]), float(value[1]), float(value[2]))
    return default


def binary_record_size(header: bytes) -> int:
    """The size of the record that starts with `header` (at least 6 bytes): 96, 160, or 0 if not a record."""
    if len(header) < 6:
        return 0
    magic, size = struct.unpack_from("<IH", header)
    if (magic, size) in ((_MAGIC, BINARY_RECORD_SIZE), (_MAGIC_V2, BINARY_RECORD_V2_SIZE)):
        return size
    return 0


def decode_binary_record(record: bytes, device_names: Optional[Dict[int, str]] = None) -> Rate:
    """One binary record of either version; ProtocolError if its magic or size is wrong."""
    size = binary_record_size(record)
    if size == 0 or len(record) != size:
        raise ProtocolError(f"not a binary RATE record ({len(record)} bytes, header {bytes(record[:6])!r})")
    (_magic, _size, flags, index, state, seq, t_ns, gx, gy, gz, bx, by, bz, sx, sy, sz,
     drops) = _BINARY.unpack_from(record)
    names = device_names or {}
    extra: dict = {}
    if size == BINARY_RECORD_V2_SIZE:
        v = _BINARY_V2.unpack(record)
        extra["gyro_sigma"] = (v[17], v[18], v[19])
        if flags & _FLAG_TEMP:
            extra["temp_c"] = v[20]
        if flags & _FLAG_ACCEL:
            extra["accel"] = (v[21], v[22], v[23])
        extra["raw"] = (v[24], v[25], v[26])
    return Rate(device=names.get(index, str(index)), seq=seq, t_ns=t_ns, gyro=(gx, gy, gz),
                bias=(bx, by, bz), bias_sigma=(sx, sy, sz),
                state=_STATE_CODES[state] if state < len(_STATE_CODES) else str(state), drops=drops, **extra)


def _clock_of(msg: dict) -> Optional[ClockOffsets]:
    c = msg.get("clock")
    if not isinstance(c, dict) or not isinstance(c.get("realtime_offset_ns"), int):
        return None
    return ClockOffsets(int(c["realtime_offset_ns"]), int(c.get("boottime_offset_ns", 0)),
                        int(c.get("measured_t_ns", 0)), int(c.get("uncertainty_ns", 0)))


def _rate_of(msg: dict) -> Rate:
    try:
        return Rate(device=msg["device"], seq=int(msg["seq"]), t_ns=int(msg["t_ns"]), gyro=_vec(msg["gyro"]),
                    bias=_vec(msg["bias"]), bias_sigma=_vec(msg["bias_sigma"]), state=msg["state"],
                    raw=_vec(msg["raw"]) if "raw" in msg else None, drops=int(msg.get("drops", 0)),
                    gyro_sigma=_vec(msg["gyro_sigma"]) if "gyro_sigma" in msg else None,
                    accel=_vec(msg["accel"]) if "accel" in msg else None,
                    temp_c=float(msg["temp_c"]) if "temp_c" in msg else None,
                    frame=str(msg["frame"]) if "frame" in msg else None)
    except (KeyError, TypeError, ValueError) as e:
        raise ProtocolError(f"malformed RATE line: {msg!r}") from e


def _device_status_of(d: dict) -> DeviceStatus:
    health = d.get("source_health") or {}
    return DeviceStatus(device=d.get("device", ""), source=d.get("source", ""), state=d.get("state", ""),
                        method=d.get("method", ""), rate_hz=float(d.get("rate_hz", 0)),
                        rate_measured_hz=float(d.get("rate_measured_hz", 0)),
                        # null before any data: no estimate, an unknown bias and an infinite sigma
                        bias=_vec(d.get("bias"), (math.nan,) * 3),
                        bias_sigma=_vec(d.get("bias_sigma"), (math.inf,) * 3), still=bool(d.get("still", False)),
                        still_s=float(d.get("still_s", 0)), samples=int(d.get("samples", 0)),
                        gaps=int(d.get("gaps", 0)), connected=bool(health.get("connected", False)),
                        last_error=str(health.get("last_error", "")), raw=d)


class Client:
    """One connection to gyrod. Connects and checks VERSION at construction.

    timeout is how long to wait for VERSION: a socket-activated gyrod starts
    on the first connection, which takes seconds on a slow board.
    """

    def __init__(self, socket: str = DEFAULT_SOCKET, timeout: float = CONNECT_TIMEOUT_S):
        self._sock = _socket.socket(_socket.AF_UNIX, _socket.SOCK_STREAM | _socket.SOCK_CLOEXEC)
        try:
            self._sock.connect(socket)
        except OSError as e:
            self._sock.close()
            raise ConnectError(f"cannot connect to gyrod at {socket}: {e.strerror}", e.errno) from e
        self._sock.setblocking(False)
        self._buf = bytearray()
        self._pending: collections.deque = collections.deque()  # records read while waiting for a reply
        self._binary = False
        self.clock: Optional[ClockOffsets] = None  # gyrod's clock offsets, from WATCH and CLOCK lines
        self._names: Dict[int, str] = {}
        try:
            greeting = self._read_line(timeout)
            msg = self._parse(greeting)
            if msg.get("class") != "VERSION":
                raise ProtocolError(f"expected VERSION, got {greeting[:200]!r}")
            self.version = Version(str(msg.get("release", "")), int(msg.get("proto", 0)))
            if self.version.proto != PROTOCOL_VERSION:
                raise VersionMismatch(f"gyrod speaks protocol {self.version.proto}, this client {PROTOCOL_VERSION}")
        except BaseException:
            self._sock.close()
            raise

    # --- The connection ---------------------------------------------------------

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def fileno(self) -> int:
        return self._sock.fileno()

    def _fill(self, deadline: float) -> None:
        remaining = deadline - time.monotonic()
        if remaining <= 0 or not select.select([self._sock], [], [], remaining)[0]:
            raise Timeout("no answer from gyrod in time")
        try:
            chunk = self._sock.recv(65536)
        except BlockingIOError:
            return
        except OSError as e:
            raise GyrodError(f"receive failed: {e.strerror}") from e
        if not chunk:
            raise Closed("gyrod closed the connection")
        self._buf += chunk

    def _read_line(self, timeout: float) -> bytes:
        deadline = time.monotonic() + timeout
        while True:
            nl = self._buf.find(b"\n")
            if nl >= 0:
                line = bytes(self._buf[:nl])
                del self._buf[:nl + 1]
                return line
            self._fill(deadline)

    def _read_item(self, timeout: float) -> Union[bytes, Rate]:
        """A JSON line (bytes) or, on a binary watch, a decoded record."""
        deadline = time.monotonic() + timeout
        while not self._buf:
            self._fill(deadline)
        if self._buf[0:1] == b"{":
            return self._read_line(max(0.0, deadline - time.monotonic()))
        while len(self._buf) < 6:
            self._fill(deadline)
        size = binary_record_size(bytes(self._buf[:6]))
        if size == 0:
            raise ProtocolError(f"not a binary record: the stream is out of step ({bytes(self._buf[:6])!r})")
        while len(self._buf) < size:
            self._fill(deadline)
        record = bytes(self._buf[:size])
        del self._buf[:size]
        return decode_binary_record(record, self._names)

    @staticmethod
    def _parse(line: bytes) -> dict:
        try:
            msg = json.loads(line)
        except ValueError as e:
            raise ProtocolError(f"not JSON: {line[:200]!r}") from e
        if not isinstance(msg, dict):
            raise ProtocolError(f"not a JSON object: {line[:200]!r}")
        return msg

    def send(self, request: dict) -> None:
        """One request object, for requests this module does not name."""
        data = (json.dumps(request, separators=(",", ":")) + "\n").encode()
        self._sock.setblocking(True)
        try:
            self._sock.sendall(data)
        except OSError as e:
            raise GyrodError(f"send failed: {e.strerror}") from e
        finally:
            self._sock.setblocking(False)

    def request(self, request: dict, reply_class: str, timeout: float = 5.0) -> dict:
        """Sends a request and returns its reply; Refused for an ERROR line."""
        self.send(request)
        deadline = time.monotonic() + timeout
        while True:
            item = self._read_item(max(0.0, deadline - time.monotonic()))
            if isinstance(item, Rate):
                self._pending.append(item)
                continue
            msg = self._parse(item)
            cls = msg.get("class")
            if cls in ("WATCH", "CLOCK"):
                self.clock = _clock_of(msg) or self.clock
            if cls == reply_class:
                return msg
            if cls == "ERROR":
                raise Refused(str(msg.get("message", "")))
            if cls in ("RATE", "DEVICE"):
                self._pending.append(msg)

    # --- Requests ---------------------------------------------------------------

    def status(self, device: Optional[str] = None, timeout: float = 5.0) -> DaemonStatus:
        req = {"cmd": "status"}
        if device:
            req["device"] = device
        msg = self.request(req, "STATUS", timeout)
        return DaemonStatus(uptime_s=float(msg.get("uptime_s", 0)), clients=int(msg.get("clients", 0)),
                            drops=int(msg.get("drops", 0)), state_writes=int(msg.get("state_writes", 0)),
                            state_write_errors=int(msg.get("state_write_errors", 0)),
                            devices=[_device_status_of(d) for d in msg.get("devices", []) if isinstance(d, dict)],
                            raw=msg)

    def devices(self, timeout: float = 5.0) -> List[DeviceInfo]:
        msg = self.request({"cmd": "devices"}, "DEVICES", timeout)
        return [DeviceInfo(str(d.get("device", "")), str(d.get("source", "")), float(d.get("rate_hz", 0)),
                           int(d.get("index", 0)), str(d.get("frame", d.get("device", ""))))
                for d in msg.get("devices", []) if isinstance(d, dict)]

    def recalibrate(self, device: Optional[str] = None, timeout: float = 5.0) -> List[str]:
        """The devices whose calibration restarts."""
        req = {"cmd": "recalibrate"}
        if device:
            req["device"] = device
        return [str(d) for d in self.request(req, "RECALIBRATE", timeout).get("devices", [])]

    def reload(self, timeout: float = 15.0) -> dict:
        """gyrod reads its configuration again; the RELOAD reply says what changed."""
        return self.request({"cmd": "reload"}, "RELOAD", timeout)

    def stored_calibrations(self, device: Optional[str] = None, timeout: float = 10.0) -> List[StoredCalibration]:
        req = {"cmd": "state"}
        if device:
            req["device"] = device
        msg = self.request(req, "STATE", timeout)
        return [StoredCalibration(str(d.get("device", "")), str(d.get("file", "")), d.get("state"),
                                  str(d.get("message", ""))) for d in msg.get("devices", []) if isinstance(d, dict)]

    def forget(self, device: Optional[str] = None, timeout: float = 10.0) -> List[str]:
        """Drops the stored calibration (kept aside as *.forgotten); the device calibrates from scratch."""
        req = {"cmd": "forget"}
        if device:
            req["device"] = device
        return [str(d.get("device", "")) for d in self.request(req, "FORGET", timeout).get("devices", [])]

    def import_calibration(self, state: dict, device: Optional[str] = None, timeout: float = 10.0) -> StoredCalibration:
        """Stores a state (an export, or {"bias_rad_s":[..],"sigma_rad_s":[..]}), served at once as the prior."""
        if not isinstance(state, dict):
            raise TypeError("state must be a dict (an export's object)")
        req = {"cmd": "import", "state": state}
        if device:
            req["device"] = device
        msg = self.request(req, "IMPORT", timeout)
        return StoredCalibration(str(msg.get("device", "")), str(msg.get("file", "")), msg.get("state"))

    def wait_calibrated(self, timeout: float, device: Optional[str] = None, state: str = "calibrated") -> None:
        """Until every device (or `device`) is calibrated (or in `state`); Timeout after `timeout` s."""
        deadline = time.monotonic() + timeout
        while True:
            devs = self.status(device).devices
            reached = bool(devs) and all(
                (d.state in CALIBRATED_STATES) if state == "calibrated" else d.state == state for d in devs)
            if reached:
                return
            if time.monotonic() >= deadline:
                who = device or "every device"
                raise Timeout(f"timed out after {timeout:g} s waiting for {who} to be {state}")
            time.sleep(0.2)

    # --- Watching ---------------------------------------------------------------

    def watch(self, rate: float = 0, raw: bool = False, binary: bool = False, device: Optional[str] = None,
              timeout: Optional[float] = None, version: int = 1) -> Iterator[Union[Rate, DeviceEvent]]:
        """Rate records (and DEVICE events) as they come. `rate` averages to that
        many per second (0: every sample); `raw` adds the uncorrected rate (JSON
        only); `binary` uses the binary records, 96 bytes (`version` 1) or 160
        with accel, temperature, gyro_sigma and raw (`version` 2). Each Rate
        comes with realtime_ns and boottime_ns from gyrod's clock offsets
        (self.clock). With `timeout`, Timeout is raised when nothing came for
        that long; the iterator ends when gyrod closes the connection."""
        if raw and binary:
            raise ValueError("raw rates come with JSON records only (binary=False)")
        if binary:
            self._names = {d.index: d.device for d in self.devices()}
        req: dict = {"cmd": "watch"}
        if device:
            req["device"] = device
        if rate:
            req["rate"] = rate
        if raw:
            req["raw"] = True
        if binary:
            req["format"] = "binary"
            if version != 1:
                req["version"] = version
        self.request(req, "WATCH")
        self._binary = binary
        return self._records(timeout)

    def _stamped(self, r: Rate) -> Rate:
        if self.clock is None:
            return r
        return dataclasses.replace(r, realtime_ns=r.t_ns + self.clock.realtime_offset_ns,
                                   boottime_ns=r.t_ns + self.clock.boottime_offset_ns)

    def unwatch(self, timeout: float = 5.0) -> None:
        self.request({"cmd": "unwatch"}, "WATCH", timeout)
        self._pending.clear()

    def _records(self, timeout: Optional[float]) -> Iterator[Union[Rate, DeviceEvent]]:
        while True:
            if self._pending:
                item = self._pending.popleft()
            else:
                try:
                    item = self._read_item(timeout if timeout is not None else 1e9)
                except Closed:
                    return
            if isinstance(item, Rate):
                yield self._stamped(item)
                continue
            msg = item if isinstance(item, dict) else self._parse(item)
            cls = msg.get("class")
            if cls == "RATE":
                yield self._stamped(_rate_of(msg))
            elif cls == "CLOCK":
                self.clock = _clock_of(msg) or self.clock
            elif cls == "DEVICE":
                yield DeviceEvent(str(msg.get("device", "")), str(msg.get("state", "")), str(msg.get("message", "")))
            # Other classes (replies to requests sent by hand) are not records.
