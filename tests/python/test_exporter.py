"""gyrod-exporter against the real gyrod: a scrape that promtool accepts, a
real Prometheus server that scrapes it and answers a query for the bias
sigma, socket activation, and gyrod_up 0 when gyrod is away.

Run by ctest with GYROD_BIN, GYROD_EXPORTER (the script) and PYTHONPATH (the
gyrod package as the build tree holds it). SKIPPED without
python3-prometheus-client, promtool or prometheus (tools/deps installs them).
"""
import importlib.machinery
import json
import os
import shutil
import socket
import subprocess
import tempfile
import time
import types
import unittest
import urllib.request
import urllib.parse

from test_gyrod_client import GyrodProcess

EXPORTER = os.environ.get("GYROD_EXPORTER", "")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url: str, timeout: float = 5.0) -> str:
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read().decode()


def wait_for(url: str, timeout: float = 20.0) -> str:
    deadline = time.monotonic() + timeout
    while True:
        try:
            return get(url)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def samples(text: str) -> dict:
    """name{labels} -> value, from the text exposition format."""
    out = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            key, _, value = line.rpartition(" ")
            out[key] = float(value)
    return out


class Exporter:
    def __init__(self, gyrod_socket: str, argv=(), activate=False):
        self.port = free_port()
        self.log = tempfile.TemporaryFile()
        cmd = ["/usr/bin/python3", EXPORTER, "--socket", gyrod_socket, *argv]
        if activate:  # systemd's way: the listening socket as fd 3
            # It passes no environment on but what -E names: the build tree's package path.
            cmd = ["systemd-socket-activate", "-l", f"127.0.0.1:{self.port}", "-E", "PYTHONPATH", *cmd]
        else:
            cmd += ["--listen", f"127.0.0.1:{self.port}"]
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT)
        self.url = f"http://127.0.0.1:{self.port}/metrics"

    def close(self):
        self.proc.terminate()
        self.proc.wait(timeout=10)
        self.log.close()


@unittest.skipUnless(EXPORTER, "GYROD_EXPORTER is not set")
class DeviceMetrics(unittest.TestCase):
    """The exporter's metrics from a STATUS device as docs/protocol.md has it."""

    def test_the_shape_deviate_is_a_gauge_once_weighed_and_absent_before(self):
        try:
            import prometheus_client  # noqa: F401
        except ImportError:
            self.skipTest("python3-prometheus-client is not installed: tools/deps installs it")
        loader = importlib.machinery.SourceFileLoader("gyrod_exporter", EXPORTER)
        module = types.ModuleType(loader.name)
        loader.exec_module(module)
        settling = {"settle_s": 1.5, "transient_sigma_rad_s": [1e-3] * 3, "early_offset_probability": 0.3,
                    "offset_in_progress_probability": 0.3, "boots": 2, "shape": "learned", "profiles": 2}
        weighed = {"device": "weighed", "settling": {**settling, "shape_sigmas": 9.1}}
        first = {"device": "first", "settling": {**settling, "shape": "exponential", "shape_sigmas": None}}
        possible = {"device": "possible", "settling": {**settling, "shape": "exponential", "shape_sigmas": 2.0,
                                                       "shape_possible": 0.5}}
        families = {f.name: f for f in module.device_metrics([weighed, first, possible])}
        samples = {s.labels["device"]: s.value for s in families["gyrod_settling_shape_sigmas"].samples}
        self.assertEqual(samples, {"weighed": 9.1, "possible": 2.0})
        shares = {s.labels["device"]: s.value for s in families["gyrod_settling_shape_possible"].samples}
        self.assertEqual(shares, {"weighed": 0.0, "first": 0.0, "possible": 0.5})
        learned = {s.labels["device"]: s.value for s in families["gyrod_settling_shape_learned"].samples}
        self.assertEqual(learned, {"weighed": 1.0, "first": 0.0, "possible": 0.0})


@unittest.skipUnless(EXPORTER and os.environ.get("GYROD_BIN"), "GYROD_EXPORTER and GYROD_BIN are not set")
class AgainstGyrod(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.g = GyrodProcess("sim:seed=91,rate=200")
        cls.device = "sim-sim0-s91"

    @classmethod
    def tearDownClass(cls):
        cls.g.close()

    def exporter(self, **kw) -> Exporter:
        e = Exporter(self.g.socket, **kw)
        self.addCleanup(e.close)
        return e

    def test_a_scrape_has_every_metric_and_promtool_accepts_it(self):
        e = self.exporter()
        text = wait_for(e.url)
        m = samples(text)
        self.assertEqual(m["gyrod_up"], 1.0)
        dev = f'device="{self.device}"'
        for axis in "xyz":
            self.assertGreater(m[f'gyrod_bias_sigma_rad_s{{axis="{axis}",{dev}}}'], 0)
            self.assertIn(f'gyrod_bias_rad_s{{axis="{axis}",{dev}}}', m)
        for name in ("gyrod_samples_total", "gyrod_gaps_total", "gyrod_time_errors_total",
                     "gyrod_nonfinite_samples_total", "gyrod_absurd_samples_total",
                     "gyrod_temperature_celsius", "gyrod_rate_measured_hz", "gyrod_early_offset_probability",
                     "gyrod_offset_in_progress_probability", "gyrod_settling_shape_learned"):
            self.assertIn(f"{name}{{{dev}}}", m, name)
        for name in ("gyrod_clients", "gyrod_drops_total", "gyrod_state_write_errors_total", "gyrod_reloads_total"):
            self.assertIn(name, m)
        self.assertEqual(sum(v for k, v in m.items() if k.startswith("gyrod_device_state{")), 1.0)  # one state
        # Counters are counters: TYPE counter, and only _total samples.
        self.assertTrue("# TYPE gyrod_samples counter" in text or "# TYPE gyrod_samples_total counter" in text)
        if not shutil.which("promtool"):
            self.skipTest("promtool (Debian prometheus) is not installed: tools/deps installs it")
        check = subprocess.run(["promtool", "check", "metrics"], input=text.encode(), capture_output=True)
        problems = [l for l in check.stdout.decode().splitlines() + check.stderr.decode().splitlines() if l.strip()]
        # Exit 1 is a malformed exposition; 3 lint. The only lint accepted: the
        # unit suffix (_rad_s) the protocol's own field names carry.
        self.assertIn(check.returncode, (0, 3), problems)
        for p in problems:
            self.assertIn("abbreviated units", p)

    def test_counters_grow_between_scrapes(self):
        e = self.exporter()
        key = f'gyrod_samples_total{{device="{self.device}"}}'
        first = samples(wait_for(e.url))[key]
        time.sleep(0.5)
        self.assertGreater(samples(get(e.url))[key], first)

    def test_socket_activated_exporter_serves_on_the_passed_socket(self):
        if not shutil.which("systemd-socket-activate"):
            self.skipTest("systemd-socket-activate is not installed")
        e = self.exporter(activate=True)
        self.assertEqual(samples(wait_for(e.url))["gyrod_up"], 1.0)

    def test_a_real_prometheus_scrapes_it_and_answers_a_query(self):
        if not shutil.which("prometheus"):
            self.skipTest("prometheus (Debian's) is not installed: tools/deps installs it")
        e = self.exporter()
        wait_for(e.url)
        work = tempfile.TemporaryDirectory(prefix="gyrod-prom-")
        self.addCleanup(work.cleanup)
        config = os.path.join(work.name, "prometheus.yml")
        with open(config, "w") as f:
            f.write("global:\n  scrape_interval: 1s\n  evaluation_interval: 1s\n"
                    "scrape_configs:\n  - job_name: gyrod\n    static_configs:\n"
                    f"      - targets: ['127.0.0.1:{e.port}']\n")
        port = free_port()
        log = open(os.path.join(work.name, "log"), "wb")
        self.addCleanup(log.close)
        prom = subprocess.Popen(["prometheus", f"--config.file={config}",
                                 f"--storage.tsdb.path={os.path.join(work.name, 'data')}",
                                 f"--web.listen-address=127.0.0.1:{port}"], stdout=log, stderr=subprocess.STDOUT)

        def stop():
            prom.terminate()
            prom.wait(timeout=20)
        self.addCleanup(stop)
        query = f"http://127.0.0.1:{port}/api/v1/query?" + urllib.parse.urlencode(
            {"query": 'gyrod_bias_sigma_rad_s{axis="x"}'})
        deadline = time.monotonic() + 60
        result = []
        while not result and time.monotonic() < deadline:
            time.sleep(0.5)
            try:
                answer = json.loads(get(query))
            except OSError:
                continue  # not up yet
            result = answer.get("data", {}).get("result", [])
        with open(os.path.join(work.name, "log"), errors="replace") as f:
            self.assertTrue(result, "no gyrod_bias_sigma_rad_s in Prometheus after 60 s:\n" + f.read()[-3000:])
        self.assertEqual(result[0]["metric"]["device"], self.device)
        self.assertEqual(result[0]["metric"]["job"], "gyrod")
        self.assertGreater(float(result[0]["value"][1]), 0)


@unittest.skipUnless(EXPORTER, "GYROD_EXPORTER is not set")
class WithoutGyrod(unittest.TestCase):
    def test_gyrod_away_is_gyrod_up_0_not_an_error_page(self):
        with tempfile.TemporaryDirectory() as d:
            e = Exporter(os.path.join(d, "nothing.sock"))
            try:
                m = samples(wait_for(e.url))
                self.assertEqual(m["gyrod_up"], 0.0)
                self.assertFalse(any(k.startswith("gyrod_bias") for k in m))
            finally:
                e.close()

    def test_a_bad_listen_address_is_refused(self):
        r = subprocess.run(["/usr/bin/python3", EXPORTER, "--listen", "nowhere"], capture_output=True)
        self.assertEqual(r.returncode, 2)
        self.assertIn("ADDR:PORT", r.stderr.decode())


if __name__ == "__main__":
    unittest.main()
