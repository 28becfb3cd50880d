#!/usr/bin/env python3
"""Tacho pulse streams from a Modbus DAQ through the real vibfused (docs/orders.md, "Where pulses
come from"): Debian's pymodbus server (tests/modbus/peer_server.py --tacho-hz, an independent
encoder) serves a 10 Hz keyphasor on the same 200 Hz sample clock as its vibration block, in the
two formats the modbus source reads:

* the pulse counter (block counts: pulses): a uint16 counter, started near 65535 so that it wraps
  during the run, with the sample index of its last increment; polled every 0.05 s (half a pulse
  a poll: most reports repeat the count); once, the counter steps back by 3 (reverse rotation,
  counted and dropped). Reports slower than the pulses (skipped pulses) are tested at the decoder
  level (tests/can/pulse_counter_test.cpp): through the daemon the speed then reads low between
  reports (docs/orders.md);
* the pulse-time block: a uint32 pulse counter with the times of the latest 8 pulses.

Both give the shaft speed the peer's shaft turns at, state ok, and their counters (wraps,
reverse steps, interpolated pulses) in the scrape. Every wait is bounded.

Usage: tacho_modbus_test.py VIBFUSED [unittest args]   (ctest runs one test per invocation)
"""
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vibfused_test import free_port, http_get, metric, wait_for  # noqa: E402

VIBFUSED = None
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PEER = os.path.join(ROOT, "tests", "modbus", "peer_server.py")
SYSTEM_PYTHON = "/usr/bin/python3"  # Debian's, where python3-pymodbus lives
SHAFT_HZ = 10.0
RATE_HZ = 200.0

# The vibration channel as in modbus_e2e_test.py (the peer's int16 block and live float32), plus
# the keyphasor stream {tacho}.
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
        - {tacho}
streams:
  - {{name: piezo, unit: g, rate_hz: 200}}
  - {{name: quartz, unit: g, rate_hz: 20}}
  - {{name: kp, rate_hz: 200, kind: pulses, tacho: {{pulses_per_rev: 1, timeout_s: 2{bits}}}}}
channels:
  - name: mill
    high: piezo
    low: quartz
    ratio: 10
    tacho: kp
    max_low_delay_s: 3
    degraded_after_periods: 100
    fusion: {{denoise: {{signal_bandwidth_hz: 40}}}}
outputs:
  metrics: {{window_s: 0.5}}
http: {{listen: "127.0.0.1:{metrics_port}"}}
logging: {{level: info, journal: "off"}}
"""
PULSE_COUNTER = ("{name: kp, address: 5001, type: uint32, poll_period_s: 0.05, "
                 "block: {counter_address: 5000, counter_type: uint16, samples: 1, "
                 "counts: pulses}}")
PULSE_TIMES = ("{name: kp, address: 5102, type: uint32, poll_period_s: 0.05, "
               "block: {counter_address: 5100, counter_type: uint32, samples: 8}}")


def num(text, name, labels=None):
    v = metric(text, name, labels)
    return -1.0 if v is None else v


class TachoModbusTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfused-tacho-")
        self.procs = []
        self.log = None

    def tearDown(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(5)
            if p.stdout:
                p.stdout.close()
        if self.log:
            self.log.close()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def start(self, tacho, bits, peer_args):
        # Sample 0 of the peer 2 s ago: the 8-pulse window is full from the first read.
        peer = subprocess.Popen(
            [SYSTEM_PYTHON, PEER, "--tcp-port", "0", "--rate", str(RATE_HZ), "--block", "64",
             "--epoch", "%.6f" % (time.time() - 2.0), "--tacho-hz", str(SHAFT_HZ)] + peer_args,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.procs.append(peer)
        line = ""
        end = time.monotonic() + 15
        while time.monotonic() < end and not line.startswith("READY"):
            line = peer.stdout.readline()
            if not line and peer.poll() is not None:
                break
        self.assertTrue(line.startswith("READY"), "peer_server.py did not start: %r" % line)
        self.port = int(line.split()[1])
        self.metrics_port = free_port()
        path = os.path.join(self.tmp, "vibfused.yaml")
        with open(path, "w") as f:
            f.write(CONFIG.format(port=self.port, metrics_port=self.metrics_port, tacho=tacho,
                                  bits=bits))
        self.log_path = os.path.join(self.tmp, "vibfused.log")
        self.log = open(self.log_path, "w")
        env = {k: v for k, v in os.environ.items()
               if k not in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "JOURNAL_STREAM")}
        self.procs.append(subprocess.Popen([VIBFUSED, "--config", path], stdout=self.log,
                                           stderr=subprocess.STDOUT, env=env))
        self.dev = {"source": "daq", "device": "127.0.0.1:%d" % self.port}

    def logs(self):
        with open(self.log_path) as f:
            return f.read()

    def wait_scrape(self, pred, timeout):
        def ok():
            t = http_get("http://127.0.0.1:%d/metrics" % self.metrics_port)
            return t if t and pred(t) else None
        return wait_for(ok, timeout)

    def assert_speed(self, t):
        """The tacho is ok and reads the peer's shaft speed. The pulses reach the fusion thread a
        poll and a flush after the signal they belong to, and while none is newer than one
        interval the decoder bounds the speed by the time since the last one (a slowing shaft,
        docs/orders.md): so the speed is taken as the highest of the scrapes over 1.5 s, and
        the dips are bounded."""
        self.assertEqual(metric(t, "vibfuse_tacho_state", {"channel": "mill", "state": "ok"}),
                         1.0)
        speeds = []
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            text = http_get("http://127.0.0.1:%d/metrics" % self.metrics_port)
            v = metric(text or "", "vibfuse_shaft_speed_hz", {"channel": "mill", "source": "tacho"})
            if v is not None:
                speeds.append(v)
            time.sleep(0.05)
        self.assertGreater(len(speeds), 5)
        # The peer's pulses are whole samples apart (20 samples a revolution at 200 Hz).
        self.assertAlmostEqual(max(speeds), SHAFT_HZ, delta=SHAFT_HZ * 0.01)
        # A pulse at most ~4 intervals (0.4 s) behind the signal, on a loaded machine or under
        # qemu-user; never 0 (lost) or NaN.
        self.assertGreater(min(speeds), SHAFT_HZ * 0.25, speeds)

    def test_pulse_counter_wrap_repeat_and_reverse(self):
        # About 10 pulses have passed at the start: the uint16 counter wraps ~4 s later, and it
        # steps back 8 s after the peer started.
        self.start(PULSE_COUNTER, "", ["--tacho-counter-offset", str(65536 - 10 - 40),
                                       "--tacho-reverse-after", "8"])
        kp = {"stream": "kp"}
        ok = lambda t: (metric(t, "vibfuse_tacho_state", {"channel": "mill", "state": "ok"})
                        == 1.0)
        t1 = self.wait_scrape(ok, 15)
        self.assertIsNotNone(t1, "tacho never ok; log:\n" + self.logs())
        self.assert_speed(t1)
        t2 = self.wait_scrape(
            lambda t: ok(t)
            and num(t, "vibfuse_source_modbus_pulse_wraps_total", self.dev) >= 1
            and num(t, "vibfuse_source_modbus_pulse_reverse_total", self.dev) >= 1
            and num(t, "vibfuse_tacho_pulses_total", dict(kp, result="accepted"))
            > num(t1, "vibfuse_tacho_pulses_total", dict(kp, result="accepted")) + 20, 20)
        self.assertIsNotNone(t2, "no wrap, reverse step or pulses; log:\n" + self.logs())
        self.assert_speed(t2)
        self.assertEqual(metric(t2, "vibfuse_source_modbus_pulse_wraps_total", self.dev),
                         1.0)
        self.assertEqual(metric(t2, "vibfuse_source_modbus_pulse_reverse_total", self.dev), 1.0)
        # Half a pulse per poll: about every other report repeats the count (no new pulse).
        self.assertGreater(metric(t2, "vibfuse_source_modbus_repeated_reads_total", self.dev),
                           10.0)
        for r in ("interpolated", "double", "backwards", "non_finite"):
            self.assertEqual(metric(t2, "vibfuse_tacho_pulses_total", dict(kp, result=r)), 0.0, r)
        self.assertEqual(metric(t2, "vibfuse_tacho_lost_total", kp), 0.0)

    def test_pulse_time_block(self):
        self.start(PULSE_TIMES, ", position_bits: 32", [])
        kp = {"stream": "kp"}
        ok = lambda t: (metric(t, "vibfuse_tacho_state", {"channel": "mill", "state": "ok"})
                        == 1.0)
        t1 = self.wait_scrape(ok, 15)
        self.assertIsNotNone(t1, "tacho never ok; log:\n" + self.logs())
        self.assert_speed(t1)
        t2 = self.wait_scrape(
            lambda t: ok(t) and num(t, "vibfuse_tacho_pulses_total", dict(kp, result="accepted"))
            > num(t1, "vibfuse_tacho_pulses_total", dict(kp, result="accepted")) + 30, 15)
        self.assertIsNotNone(t2, "pulses stopped; log:\n" + self.logs())
        self.assert_speed(t2)
        # Every pulse is in an 8-pulse window at 20 Hz polls: none is missing or spurious.
        for r in ("interpolated", "double", "backwards", "non_finite"):
            self.assertEqual(metric(t2, "vibfuse_tacho_pulses_total", dict(kp, result=r)), 0.0, r)


if __name__ == "__main__":
    VIBFUSED = sys.argv.pop(1)
    unittest.main()
