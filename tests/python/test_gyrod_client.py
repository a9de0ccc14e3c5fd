"""System tier, python3-gyrod: the Python client against the real gyrod binary.

Run by ctest with GYROD_BIN (the gyrod to start), GYROD_RELEASE_FILE (the
build's <gyrod/version.h>, whose version it must report) and PYTHONPATH (the
package under test, as the build tree holds it) set.
"""
import errno
import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import gyrod

GYROD_BIN = os.environ.get("GYROD_BIN", "")


class GyrodProcess:
    """The real gyrod on a simulated device, in a temp dir of its own."""

    def __init__(self, source: str, extra=()):
        self.dir = tempfile.TemporaryDirectory(prefix="gyrod-py-")
        self.socket = os.path.join(self.dir.name, "s")
        self.log = open(os.path.join(self.dir.name, "log"), "wb")
        self.proc = subprocess.Popen(
            [GYROD_BIN, "--config", "/dev/null", "--socket", self.socket, "--state-dir",
             os.path.join(self.dir.name, "state"), "--source", source, *extra],
            stdout=self.log, stderr=subprocess.STDOUT)
        # Up means accepting: the path exists from bind(), a moment before
        # listen(), and a connect in between is refused (seen on a loaded
        # emulated board).
        deadline = time.monotonic() + 20
        while not self.accepts():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("gyrod did not come up: " + self.read_log())
            time.sleep(0.02)

    def accepts(self) -> bool:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            try:
                s.connect(self.socket)
                return True
            except OSError:
                return False

    def read_log(self) -> str:
        with open(os.path.join(self.dir.name, "log"), errors="replace") as f:
            return f.read()

    def stop(self) -> int:
        self.proc.terminate()
        code = self.proc.wait(timeout=20)
        self.log.close()
        return code

    def close(self):
        if self.proc.poll() is None:
            self.stop()
        self.dir.cleanup()


@unittest.skipUnless(GYROD_BIN and os.access(GYROD_BIN, os.X_OK), "GYROD_BIN is not an executable gyrod")
class AgainstGyrod(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.g = GyrodProcess("sim:seed=81")
        cls.device = "sim-sim0-s81"

    @classmethod
    def tearDownClass(cls):
        cls.g.close()

    def client(self) -> gyrod.Client:
        c = gyrod.Client(self.g.socket)
        self.addCleanup(c.close)
        return c

    def test_connect_checks_the_version(self):
        c = self.client()
        self.assertEqual(c.version.proto, 1)
        with open(os.environ["GYROD_RELEASE_FILE"]) as f:  # the build's <gyrod/version.h>
            release = re.search(r'GYROD_VERSION_FULL "([^"]+)"', f.read()).group(1)
        self.assertEqual(c.version.release, release)
        self.assertTrue(c.version.release.startswith(gyrod.__version__), gyrod.__version__)  # one version

    def test_watch_json_records_are_typed_and_consecutive(self):
        c = self.client()
        recs = []
        for rec in c.watch(raw=True, timeout=5):
            if isinstance(rec, gyrod.Rate):
                recs.append(rec)
            if len(recs) == 50:
                break
        self.assertEqual(recs[0].device, self.device)
        for a, b in zip(recs, recs[1:]):
            self.assertEqual(b.seq, a.seq + 1)
            self.assertGreater(b.t_ns, a.t_ns)
        for r in recs:
            self.assertIsNotNone(r.raw)
            for i in range(3):  # corrected = raw - bias
                self.assertAlmostEqual(r.gyro[i], r.raw[i] - r.bias[i], places=9)
            self.assertIn(r.state, gyrod.CALIBRATED_STATES | {"prior", "waiting-still", "calibrating"})

    def test_binary_records_decode_through_struct_and_match_the_json(self):
        c = self.client()
        c.wait_calibrated(timeout=20)
        records = c.watch(binary=True, timeout=5)
        recs = [next(records) for _ in range(200)]
        self.assertTrue(all(isinstance(r, gyrod.Rate) for r in recs))
        self.assertEqual({r.device for r in recs}, {self.device})  # the index maps to the id
        for a, b in zip(recs, recs[1:]):
            self.assertEqual(b.seq, a.seq + 1)
        # A status asked in the middle of a binary watch: records before the reply are kept.
        status = c.status()
        after = next(records)
        self.assertEqual(after.seq, recs[-1].seq + 1)
        served = status.devices[0].bias
        for i in range(3):
            self.assertAlmostEqual(recs[-1].bias[i], served[i], delta=1e-3)
        self.assertLess(max(abs(v) for v in recs[-1].gyro), 0.05)  # still and corrected: near zero

    def test_the_whole_imu_in_json_and_binary_version_2_with_clock_stamps(self):
        c = self.client()
        records = c.watch(timeout=5)
        r = next(x for x in records if isinstance(x, gyrod.Rate))
        self.assertIsNotNone(c.clock)
        self.assertEqual(r.frame, self.device)  # no frame=: the device id
        self.assertAlmostEqual(math.sqrt(sum(a * a for a in r.accel)), 9.81, delta=0.5)
        self.assertIsNotNone(r.temp_c)
        for i in range(3):
            self.assertGreaterEqual(r.gyro_sigma[i], r.bias_sigma[i])
        # On the wall clock: a record is at most a moment old.
        self.assertLess(abs(time.time_ns() - r.realtime_ns), 1_000_000_000)
        self.assertEqual(r.realtime_ns - r.t_ns, c.clock.realtime_offset_ns)
        c2 = self.client()
        binary = c2.watch(binary=True, version=2, timeout=5)
        b = next(x for x in binary if isinstance(x, gyrod.Rate))
        self.assertEqual(b.device, self.device)
        self.assertAlmostEqual(math.sqrt(sum(a * a for a in b.accel)), 9.81, delta=0.5)
        self.assertIsNotNone(b.temp_c)
        self.assertIsNotNone(b.raw)
        for i in range(3):
            self.assertAlmostEqual(b.raw[i] - b.bias[i], b.gyro[i], delta=1e-12)
        self.assertEqual(b.realtime_ns - b.t_ns, c2.clock.realtime_offset_ns)

    def test_decimated_watch_arrives_at_the_asked_rate(self):
        c = self.client()
        ts = [r.t_ns for r, _ in zip(c.watch(rate=20, timeout=5), range(21))]
        hz = 20 / ((ts[-1] - ts[0]) * 1e-9)
        self.assertAlmostEqual(hz, 20, delta=1.5)

    def test_status_devices_recalibrate_and_wait(self):
        c = self.client()
        c.wait_calibrated(timeout=20)
        st = c.status()
        self.assertEqual(len(st.devices), 1)
        self.assertEqual(st.devices[0].device, self.device)
        self.assertIn(st.devices[0].state, gyrod.CALIBRATED_STATES)
        self.assertTrue(st.devices[0].connected)
        self.assertIn("samples", st.devices[0].raw)
        devs = c.devices()
        self.assertEqual([(d.device, d.index, d.rate_hz) for d in devs], [(self.device, 0, 200.0)])
        self.assertEqual(c.recalibrate(), [self.device])
        c.wait_calibrated(timeout=20, device=self.device)
        with self.assertRaises(gyrod.Timeout):
            c.wait_calibrated(timeout=0.5, state="no-such-state")
        with self.assertRaises(gyrod.Refused) as e:
            c.status("no-such-device")
        self.assertIn("unknown device", str(e.exception))

    def test_stored_calibration_import_and_forget(self):
        c = self.client()
        c.wait_calibrated(timeout=20)
        stored = c.stored_calibrations(self.device)
        self.assertEqual(len(stored), 1)
        self.assertIsNotNone(stored[0].state)
        self.assertIn("crc32", stored[0].state)
        self.assertEqual(c.forget(self.device), [self.device])
        self.assertIsNone(c.stored_calibrations(self.device)[0].state)
        done = c.import_calibration({"bias_rad_s": [0.01, 0.02, 0.03], "sigma_rad_s": [1e-3, 1e-3, 1e-3]},
                                    device=self.device)
        self.assertEqual(done.state["bias_rad_s"], [0.01, 0.02, 0.03])
        with self.assertRaises(gyrod.Refused):
            c.import_calibration({"bias_rad_s": [5, 0, 0], "sigma_rad_s": [1e-3, 1e-3, 1e-3]}, device=self.device)
        c.import_calibration(stored[0].state)  # the export goes back whole
        self.assertEqual(c.stored_calibrations(self.device)[0].state["history"][0],
                         stored[0].state["history"][0])

    def test_raw_with_binary_is_refused_before_asking(self):
        with self.assertRaises(ValueError):
            self.client().watch(raw=True, binary=True)

    def test_the_example_client_runs_on_the_package(self):
        example = os.path.join(os.path.dirname(__file__), "..", "..", "tools", "examples", "gyrod_client.py")
        out = subprocess.run([sys.executable, example, "--socket", self.g.socket, "--count", "5", "--rate", "20",
                              "--binary"], capture_output=True, text=True, timeout=30)
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertEqual(out.stdout.count(self.device), 5)


@unittest.skipUnless(GYROD_BIN and os.access(GYROD_BIN, os.X_OK), "GYROD_BIN is not an executable gyrod")
@unittest.skipUnless(shutil.which("systemd-socket-activate"), "systemd-socket-activate is not installed")
class SlowActivation(unittest.TestCase):
    START_DELAY_S = 5  # beyond the 2 s the client once waited, inside CONNECT_TIMEOUT_S

    def test_the_client_waits_for_a_socket_activated_gyrod_that_starts_slowly(self):
        self.assertLess(self.START_DELAY_S, gyrod.CONNECT_TIMEOUT_S)
        with tempfile.TemporaryDirectory(prefix="gyrod-py-act-") as d:
            path = os.path.join(d, "activated.sock")
            with open(os.path.join(d, "log"), "wb") as log:
                act = subprocess.Popen(
                    ["systemd-socket-activate", "-l", path, "--fdname=gyrod", "/bin/sh", "-c",
                     f'sleep {self.START_DELAY_S} && exec "$0" "$@"', GYROD_BIN, "--config", "/dev/null",
                     "--source", "sim:seed=82", "--socket", os.path.join(d, "own.sock"), "--state-dir",
                     os.path.join(d, "state")], stdout=log, stderr=subprocess.STDOUT)
            try:
                t0 = time.monotonic()
                while True:  # until systemd-socket-activate listens; the wait for VERSION is the client's
                    try:
                        c = gyrod.Client(path)
                        break
                    except gyrod.ConnectError:
                        if time.monotonic() - t0 > 10:
                            raise
                        time.sleep(0.02)
                with c:
                    waited_s = time.monotonic() - t0
                    self.assertEqual(c.version.proto, gyrod.PROTOCOL_VERSION)
                    self.assertTrue(c.status().devices)
                self.assertGreater(waited_s, self.START_DELAY_S - 1)
            finally:
                act.terminate()
                act.wait(timeout=20)


class WithoutGyrod(unittest.TestCase):
    def serve(self, lines: bytes) -> str:
        """A socket that sends `lines` to whoever connects: not gyrod."""
        d = tempfile.TemporaryDirectory()
        self.addCleanup(d.cleanup)
        path = os.path.join(d.name, "s")
        srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        srv.bind(path)
        srv.listen(1)
        self.addCleanup(srv.close)

        def run():
            conn, _ = srv.accept()
            conn.sendall(lines)
            time.sleep(0.5)
            conn.close()
        threading.Thread(target=run, daemon=True).start()
        return path

    def test_no_gyrod_is_a_connect_error_with_its_errno(self):
        with self.assertRaises(gyrod.ConnectError) as e:
            gyrod.Client("/nonexistent/gyrod.sock")
        self.assertEqual(e.exception.errno, errno.ENOENT)

    def test_another_protocol_version_is_a_mismatch(self):
        path = self.serve(b'{"class":"VERSION","release":"9.0","proto":2}\n')
        with self.assertRaises(gyrod.VersionMismatch):
            gyrod.Client(path)

    def test_garbage_is_a_protocol_error_and_silence_a_timeout(self):
        with self.assertRaises(gyrod.ProtocolError):
            gyrod.Client(self.serve(b"HTTP/1.1 200 OK\n"))
        with self.assertRaises(gyrod.Timeout):
            gyrod.Client(self.serve(b""), timeout=0.2)

    def test_a_version_2_record_decodes_and_absent_fields_stay_none(self):
        nan = float("nan")
        rec = gyrod._BINARY_V2.pack(0x32525947, 160, 2, 0, 3, 9, 456, 0.1, 0.2, 0.3, 1, 2, 3, 0.5, 0.5, 0.5, 0,
                                    0.25, 0.25, 0.25, 30.5, nan, nan, nan, 1.1, 2.2, 3.3)
        r = gyrod.decode_binary_record(rec, {0: "dev"})
        self.assertEqual((r.seq, r.t_ns, r.temp_c, r.accel), (9, 456, 30.5, None))  # flags: temp only
        self.assertEqual(r.raw, (1.1, 2.2, 3.3))
        self.assertEqual(r.gyro_sigma, (0.25, 0.25, 0.25))
        self.assertEqual(gyrod.binary_record_size(rec[:6]), 160)
        with self.assertRaises(gyrod.ProtocolError):
            gyrod.decode_binary_record(rec[:159])

    def test_a_record_with_a_bad_magic_is_refused(self):
        good = gyrod._BINARY.pack(0x31525947, 96, 0, 0, 3, 7, 123, 0.1, 0.2, 0.3, 1, 2, 3, 0.5, 0.5, 0.5, 0)
        rec = gyrod.decode_binary_record(good, {0: "dev"})
        self.assertEqual((rec.device, rec.state, rec.seq, rec.t_ns), ("dev", "calibrated", 7, 123))
        self.assertEqual(rec.gyro, (0.1, 0.2, 0.3))
        with self.assertRaises(gyrod.ProtocolError):
            gyrod.decode_binary_record(b"X" + good[1:])
        with self.assertRaises(gyrod.ProtocolError):
            gyrod.decode_binary_record(good[:95])


if __name__ == "__main__":
    unittest.main()
