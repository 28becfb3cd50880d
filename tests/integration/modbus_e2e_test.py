#!/usr/bin/env python3
"""The real vibfused with a Modbus TCP source against Debian's pymodbus server
(tests/modbus/peer_server.py, an independent encoder of a known waveform) on loopback: samples
flow into the channel, the plugin's own series (docs/metrics.md, "Source plugin series") read
connected and move, killing the server turns the state disconnected, restarting it reconnects and
the outage is counted as lost samples and a channel gap; promtool finds nothing to lint in the
scrape. Also: every shipped example in config/examples/ passes `vibfused --check-config` as a
whole daemon config, with the counts its YAML declares, and a wrong plugin setting inside a whole
example is reported with file:line:column.

Every wait is bounded; children die with this process (SIGKILL on the way out, and a SIGALRM
watchdog bounds the whole run).

Usage: modbus_e2e_test.py VIBFUSED [unittest args]   (ctest runs one test per invocation)
"""
import glob
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest

# The scrape helpers of the daemon's own integration test (same directory).
from vibfused_test import free_port, http_get, metric, wait_for

VIBFUSED = None
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PEER = os.path.join(ROOT, "tests", "modbus", "peer_server.py")
SYSTEM_PYTHON = "/usr/bin/python3"  # Debian's, where python3-pymodbus lives

# Block mode on the peer's int16 ABCD block (peer_server.py docstring: block 1 at 2000, the window
# of 64 samples at 2002, the uint16 counter right after it at 2066: one 65-register read), 200 Hz;
# the quartz stream polls the live float32 register at 300 once per 0.05 s (20 Hz = 200 / 10).
CONFIG = """
sources:
  - name: daq
    type: modbus
    settings:
      transport: tcp
      host: 127.0.0.1
      port: {port}
      response_timeout_s: 0.3
      reconnect_initial_s: 0.05
      reconnect_max_s: 0.2
      streams:
        - {{name: piezo, address: 2002, type: int16, poll_period_s: 0.05,
           block: {{counter_address: 2066, counter_type: uint16, samples: 64}}}}
        - {{name: quartz, function: input, address: 300, type: float32, poll_period_s: 0.05}}
streams:
  - {{name: piezo, unit: g, rate_hz: 200}}
  - {{name: quartz, unit: g, rate_hz: 20}}
channels:
  - name: mill
    high: piezo
    low: quartz
    ratio: 10
    # The quartz poll clock starts with the source, the piezo index is the device's counter
    # (about 1 s ahead, see the test): the quartz samples arrive up to ~1.5 s after their
    # partners, which these two settings allow.
    max_low_delay_s: 3
    degraded_after_periods: 100
    fusion: {{denoise: {{signal_bandwidth_hz: 40}}}}
outputs:
  metrics: {{window_s: 0.5}}
http: {{listen: "127.0.0.1:{metrics_port}"}}
logging: {{level: info, journal: "off"}}
"""


def num(text, name, labels=None):
    """metric() for comparisons: a series not (yet) in the scrape reads -1."""
    v = metric(text, name, labels)
    return -1.0 if v is None else v


def list_items(text, key):
    """Entries of the block list under top-level `key` of a YAML text, counted from the text
    itself (the examples write one `- ` per entry at one indentation), not by vibfuse code."""
    lines = text.splitlines()
    for i, l in enumerate(lines):
        if re.match(r"^%s:\s*(#.*)?$" % key, l):
            break
    else:
        return 0
    indent, n = None, 0
    for l in lines[i + 1:]:
        if l.strip() == "" or l.lstrip().startswith("#"):
            continue
        if not l.startswith(" "):
            break
        m = re.match(r"^( +)- ", l)
        if m and (indent is None or len(m.group(1)) == indent):
            indent = len(m.group(1))
            n += 1
    return n


class Peer:
    """peer_server.py on loopback TCP; `port` 0 picks a free one. Killed by close()."""

    def __init__(self, port, epoch):
        self.proc = subprocess.Popen(
            [SYSTEM_PYTHON, PEER, "--tcp-port", str(port), "--rate", "200", "--block", "64",
             "--epoch", "%.6f" % epoch], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True)
        line = ""
        end = time.monotonic() + 15
        while time.monotonic() < end and not line.startswith("READY"):
            line = self.proc.stdout.readline()
            if not line and self.proc.poll() is not None:
                break
        if not line.startswith("READY"):
            self.close()
            raise RuntimeError("peer_server.py did not start (python3-pymodbus?): %r" % line)
        self.port = int(line.split()[1])

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(5)
        self.proc.stdout.close()


class ModbusE2ETest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfused-modbus-")
        self.procs = []

    def tearDown(self):
        for p in self.procs:
            try:
                p.close()
            except Exception:
                pass
        shutil.rmtree(self.tmp, ignore_errors=True)

    def start_daemon(self, port):
        self.metrics_port = free_port()
        path = os.path.join(self.tmp, "vibfused.yaml")
        with open(path, "w") as f:
            f.write(CONFIG.format(port=port, metrics_port=self.metrics_port))
        self.log_path = os.path.join(self.tmp, "vibfused.log")
        log = open(self.log_path, "w")
        env = {k: v for k, v in os.environ.items()
               if k not in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "JOURNAL_STREAM")}
        proc = subprocess.Popen([VIBFUSED, "--config", path], stdout=log,
                                stderr=subprocess.STDOUT, env=env)

        class Handle:
            def close(self_inner):
                if proc.poll() is None:
                    proc.kill()
                proc.wait(5)
                log.close()
        self.procs.append(Handle())
        self.daemon = proc

    def logs(self):
        with open(self.log_path) as f:
            return f.read()

    def scrape(self):
        return http_get("http://127.0.0.1:%d/metrics" % self.metrics_port)

    def wait_scrape(self, pred, timeout):
        """The first scrape for which pred(text) holds, or None after `timeout` s."""
        def ok():
            t = self.scrape()
            return t if t and pred(t) else None
        return wait_for(ok, timeout)

    def test_samples_state_reconnect_gap_and_promtool(self):
        # The peer's sample 0 was 1 s ago, so its sample counter (the piezo stream's index) and
        # the quartz stream's poll clock (index 0 when the source starts) stay about 1 s apart
        # and pair up in the channel. A restarted peer carries on from the wall clock, like a DAQ
        # whose acquisition kept running while its Modbus interface rebooted.
        epoch = time.time() - 1.0
        peer = Peer(0, epoch)
        self.procs.append(peer)
        port = peer.port
        self.start_daemon(port)
        src = {"source": "daq"}
        dev = {"source": "daq", "device": "127.0.0.1:%d" % port}
        state = "vibfuse_source_connection_state"

        def is_state(name):
            return lambda t: metric(t, state, dict(dev, state=name)) == 1.0

        t1 = self.wait_scrape(
            lambda t: is_state("connected")(t)
            and num(t, "vibfuse_channel_samples_in_total", {"stream": "high"}) > 0, 15)
        self.assertIsNotNone(t1, "no connected source with samples in 15 s; log:\n" + self.logs())
        # Exactly one state reads 1.
        self.assertEqual(metric(t1, state, dict(dev, state="disconnected")), 0.0)
        self.assertEqual(metric(t1, state, dict(dev, state="connecting")), 0.0)
        self.assertEqual(metric(t1, "vibfuse_source_connected", src), 1.0)
        # The whole path: the channel fuses what the device delivers.
        f1 = self.wait_scrape(
            lambda t: num(t, "vibfuse_channel_samples_fused_total") > 0, 10)
        self.assertIsNotNone(f1, "nothing fused; last scrape:\n%s\nlog:\n%s"
                             % (self.scrape(), self.logs()))
        s1 = metric(t1, "vibfuse_source_modbus_samples_total", dev)
        r1 = metric(t1, "vibfuse_source_modbus_requests_total", dev)
        h1 = metric(t1, "vibfuse_channel_samples_in_total", {"stream": "high"})
        # Counters move: 200 Hz block stream + 20 Hz plain stream.
        fused1 = metric(f1, "vibfuse_channel_samples_fused_total")
        t2 = self.wait_scrape(
            lambda t: num(t, "vibfuse_source_modbus_samples_total", dev) >= s1 + 100
            and num(t, "vibfuse_channel_samples_fused_total") > fused1
            and num(t, "vibfuse_channel_low_updates_total") > 0, 10)
        self.assertIsNotNone(t2, "no samples, fusion or pairs; last scrape:\n%s\nlog:\n%s"
                             % (self.scrape(), self.logs()))
        # Quartz samples pair with piezo samples (stage-1 updates), so the channel is not degraded.
        self.assertEqual(metric(t2, "vibfuse_channel_degraded"), 0.0)
        self.assertGreater(metric(t2, "vibfuse_source_modbus_requests_total", dev), r1)
        self.assertGreater(metric(t2, "vibfuse_channel_samples_in_total", {"stream": "high"}), h1)
        self.assertEqual(metric(t2, "vibfuse_source_modbus_exceptions_total",
                                dict(dev, code="2")), 0.0)
        lost_before = metric(t2, "vibfuse_source_modbus_lost_samples_total", dev)
        gaps_before = metric(t2, "vibfuse_channel_gaps_total", {"stream": "high"})

        peer.close()  # the device's Modbus side goes away; its acquisition clock runs on
        t3 = self.wait_scrape(is_state("disconnected"), 10)
        self.assertIsNotNone(t3, "state never disconnected; log:\n" + self.logs())
        self.assertEqual(metric(t3, "vibfuse_source_connected", src), 0.0)
        # Stay down longer than the 64-sample window (0.32 s at 200 Hz): samples are lost.
        time.sleep(1.0)
        peer = Peer(port, epoch)
        self.procs.append(peer)
        t4 = self.wait_scrape(
            lambda t: is_state("connected")(t)
            and num(t, "vibfuse_source_modbus_reconnects_total", dev) >= 1
            and num(t, "vibfuse_source_modbus_lost_samples_total", dev) > lost_before
            and num(t, "vibfuse_channel_gaps_total", {"stream": "high"}) > gaps_before, 15)
        self.assertIsNotNone(t4, "no reconnect with a counted gap in 15 s; last scrape:\n%s\nlog:\n%s"
                             % (self.scrape(), self.logs()))
        # About 1.0 s x 200 Hz minus the 64 samples still in the window were lost (wide bounds:
        # the outage also includes detection and reconnect time).
        lost = metric(t4, "vibfuse_source_modbus_lost_samples_total", dev) - lost_before
        self.assertGreaterEqual(lost, 200 - 64, lost)
        self.assertLess(lost, 200 * 10, lost)
        self.assertGreaterEqual(metric(t4, "vibfuse_source_modbus_connect_failures_total", dev), 1)
        s4 = metric(t4, "vibfuse_source_modbus_samples_total", dev)
        t5 = self.wait_scrape(
            lambda t: num(t, "vibfuse_source_modbus_samples_total", dev) >= s4 + 50, 10)
        self.assertIsNotNone(t5, "samples stopped after the reconnect; log:\n" + self.logs())
        self.assertIsNone(self.daemon.poll(), "daemon must keep running")

        promtool = shutil.which("promtool")
        if promtool is None:
            self.skipTest("promtool not installed (Debian package prometheus)")
        p = subprocess.run([promtool, "check", "metrics"], input=t5, capture_output=True,
                           text=True, timeout=30)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertEqual((p.stdout + p.stderr).strip(), "", "promtool lint findings")

    def test_examples_check_config(self):
        files = sorted(glob.glob(os.path.join(ROOT, "config", "examples", "*.yaml")))
        names = {os.path.basename(f) for f in files}
        for required in ("modbus-tcp.yaml", "modbus-rtu.yaml", "can.yaml", "candump-replay.yaml"):
            self.assertIn(required, names)

        def plural(n, word):
            return "%d %s%s" % (n, word, "" if n == 1 else "s")
        for path in files:
            with self.subTest(example=os.path.basename(path)):
                with open(path) as f:
                    text = f.read()
                p = subprocess.run([VIBFUSED, "--check-config", path], capture_output=True,
                                   text=True, timeout=30)
                self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
                self.assertIn(path + ": OK: ", p.stdout)
                expect = "%s, %s, %s" % (plural(list_items(text, "sources"), "source"),
                                         plural(list_items(text, "streams"), "stream"),
                                         plural(list_items(text, "channels"), "channel"))
                self.assertIn(expect, p.stdout)

        # The plugin settings are checked as part of the whole file: a misspelt key deep inside
        # the Modbus example's register map is an error at its own line and column.
        with open(os.path.join(ROOT, "config", "examples", "modbus-tcp.yaml")) as f:
            text = f.read()
        self.assertIn("          poll_period_s: 0.03", text)
        bad = os.path.join(self.tmp, "modbus-tcp-bad.yaml")
        with open(bad, "w") as f:
            f.write(text.replace("          poll_period_s: 0.03", "          poll_periods: 0.03"))
        line = 1 + text.split("          poll_period_s: 0.03")[0].count("\n")
        p = subprocess.run([VIBFUSED, "--check-config", bad], capture_output=True, text=True,
                           timeout=30)
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertRegex(p.stderr, re.escape(bad) + r":%d:\d+: sources\[0\]\.settings\.streams\[0\]"
                         r"\.poll_periods" % line)


if __name__ == "__main__":
    VIBFUSED = os.path.abspath(sys.argv[1])
    def timed_out(signum, frame):
        raise TimeoutError("test still running after 85 s")
    # Below ctest's 90 s: a hang fails the test here, and tearDown still kills the children.
    signal.signal(signal.SIGALRM, timed_out)
    signal.alarm(85)
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
