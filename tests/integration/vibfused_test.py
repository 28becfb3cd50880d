#!/usr/bin/env python3
"""Integration tests of the real vibfused process (build/bin/vibfused): /metrics over HTTP with
values that move, promtool's lint, a real Prometheus server scraping it, SIGHUP reload (valid and
invalid), SIGTERM exit 0 within 2 s, the systemd notify protocol on a real AF_UNIX datagram
socket (and WATCHDOG=1 stopping while the fusion thread is stalled), and --check-config. Every wait is bounded; every child is killed on the way out.

Over 400 lines: the tests share one Daemon helper (process, log, metrics) and its bounded waits;
other integration scripts import it.

Usage: vibfused_test.py VIBFUSED [unittest args]   (ctest runs one test per invocation)
"""
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.request
import json

VIBFUSED = None

CONFIG = """
sources:
  - name: sim
    type: simulated
    settings:
      speed: realtime
      block_period_s: 0.02
      channels:
        - {{piezo_stream: a-piezo, quartz_stream: a-quartz, scenario: {{name: paper-sec5, seed: 1}}}}
        - {{piezo_stream: b-piezo, quartz_stream: b-quartz, scenario: {{name: paper-sec5, seed: 2}}}}
streams:
  - {{name: a-piezo, unit: g, rate_hz: 1000}}
  - {{name: a-quartz, unit: g, rate_hz: 100}}
  - {{name: b-piezo, unit: g, rate_hz: 1000}}
  - {{name: b-quartz, unit: g, rate_hz: 100}}
channels:
  - name: alpha
    high: a-piezo
    low: a-quartz
    ratio: 10
    labels: {{machine: rig, point: p1, axis: z}}
    fusion: {{drift: {{order_q: {alpha_q}}}, denoise: {{signal_bandwidth_hz: 200}}}}
  - name: beta
    high: b-piezo
    low: b-quartz
    ratio: 10
    labels: {{machine: rig, point: p2, axis: {beta_axis}}}
    fusion: {{denoise: {{signal_bandwidth_hz: 200}}}}
outputs:
  metrics: {{window_s: 0.5}}
http: {{listen: "127.0.0.1:{port}"}}
logging: {{level: info, journal: "off"}}
"""


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, timeout, step=0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    return None


def http_get(url, timeout=2.0):
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.read().decode()
    except Exception:
        return None


def metric(text, name, labels=None):
    """Value of the first sample of `name` whose labels include `labels`."""
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        m = re.match(r"^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})?\s+(\S+)", line)
        if not m or m.group(1) != name:
            continue
        got = dict(re.findall(r'([a-zA-Z_][a-zA-Z0-9_]*)="([^"]*)"', m.group(2) or ""))
        if all(got.get(k) == v for k, v in (labels or {}).items()):
            return float(m.group(3))
    return None


class Daemon:
    """A vibfused child process on a temp config; logs go to a file for assertions."""

    def __init__(self, tmp, env=None, **cfg):
        self.tmp = tmp
        self.port = free_port()
        self.path = os.path.join(tmp, "vibfused.yaml")
        self.write(**cfg)
        self.log_path = os.path.join(tmp, "vibfused.log")
        self.log = open(self.log_path, "w")
        e = dict(os.environ)
        e.pop("NOTIFY_SOCKET", None)
        e.pop("WATCHDOG_USEC", None)
        e.pop("JOURNAL_STREAM", None)
        e.update(env or {})
        self.proc = subprocess.Popen([VIBFUSED, "--config", self.path], stdout=self.log,
                                     stderr=subprocess.STDOUT, env=e)

    def write(self, alpha_q=2, beta_axis="z", port=None, raw=None):
        text = raw if raw is not None else CONFIG.format(alpha_q=alpha_q, beta_axis=beta_axis,
                                                          port=port or self.port)
        with open(self.path, "w") as f:
            f.write(text)

    def url(self):
        return "http://127.0.0.1:%d/metrics" % self.port

    def metrics(self):
        return http_get(self.url())

    def wait_metric(self, name, labels=None, timeout=10):
        def ok():
            t = self.metrics()
            return t if t and metric(t, name, labels) is not None else None
        return wait_for(ok, timeout)

    def logs(self):
        self.log.flush()
        with open(self.log_path) as f:
            return f.read()

    def wait_log(self, needle, timeout=10):
        return wait_for(lambda: needle in self.logs(), timeout)

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5)
        self.log.close()


class VibfusedTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfused-test-")
        self.children = []

    def tearDown(self):
        for c in self.children:
            try:
                c.close()
            except Exception:
                pass
        shutil.rmtree(self.tmp, ignore_errors=True)

    def start(self, **kw):
        d = Daemon(self.tmp, **kw)
        self.children.append(d)
        return d

    def test_metrics_move_and_pass_promtool(self):
        d = self.start()
        fused = {"channel": "alpha", "machine": "rig", "point": "p1", "axis": "z"}
        t1 = d.wait_metric("vibfuse_channel_samples_fused_total", fused)
        self.assertIsNotNone(t1, "no /metrics within 10 s; log:\n" + d.logs())
        time.sleep(1.0)
        t2 = d.metrics()
        a = metric(t1, "vibfuse_channel_samples_fused_total", fused)
        b = metric(t2, "vibfuse_channel_samples_fused_total", fused)
        # Real-time 1 kHz stream: about 1000 more samples after 1 s (generous bounds).
        self.assertGreater(b - a, 500, (a, b))
        self.assertLess(b - a, 3000, (a, b))
        self.assertEqual(metric(t2, "vibfuse_build_info"), 1.0)
        self.assertEqual(metric(t2, "vibfuse_channel_degraded", {"channel": "beta"}), 0.0)
        self.assertIsNotNone(metric(t2, "vibfuse_source_connected", {"source": "sim"}))
        self.assertIsNotNone(metric(t2, "vibfuse_stream_queue_fill_ratio", {"stream": "a-piezo"}))
        self.assertGreater(metric(t2, "vibfuse_fusion_block_duration_seconds_count"), 0)
        # paper-sec5 drift is about 2.2 g/s: the drift estimate must be moving away from zero.
        self.assertNotEqual(metric(t2, "vibfuse_channel_drift_meters_per_second_squared",
                                   {"channel": "alpha"}), 0.0)
        rms = metric(t2, "vibfuse_channel_fused_rms_meters_per_second_squared", {"channel": "alpha"})
        # 40 Hz sine of 1 g amplitude: RMS 0.707 g = 6.93 m/s^2, plus noise and filter effects.
        self.assertGreater(rms, 3.0)
        self.assertLess(rms, 12.0)
        promtool = shutil.which("promtool")
        if promtool is None:
            self.skipTest("promtool not installed (Debian package prometheus)")
        p = subprocess.run([promtool, "check", "metrics"], input=t2, capture_output=True,
                           text=True, timeout=30)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertEqual((p.stdout + p.stderr).strip(), "", "promtool lint findings")

    def test_prometheus_scrapes_it(self):
        prom = shutil.which("prometheus")
        if prom is None:
            self.skipTest("prometheus not installed (Debian package prometheus)")
        d = self.start()
        self.assertIsNotNone(d.wait_metric("vibfuse_build_info"), d.logs())
        pport = free_port()
        cfg = os.path.join(self.tmp, "prometheus.yml")
        with open(cfg, "w") as f:
            f.write("global: {scrape_interval: 1s, evaluation_interval: 1s}\n"
                    "scrape_configs:\n"
                    "  - job_name: vibfused\n"
                    "    static_configs: [{targets: ['127.0.0.1:%d']}]\n" % d.port)
        plog = open(os.path.join(self.tmp, "prometheus.log"), "w")
        p = subprocess.Popen([prom, "--config.file=" + cfg,
                              "--storage.tsdb.path=" + os.path.join(self.tmp, "tsdb"),
                              "--web.listen-address=127.0.0.1:%d" % pport],
                             stdout=plog, stderr=subprocess.STDOUT)
        try:
            api = "http://127.0.0.1:%d/api/v1/" % pport

            def target_up():
                t = http_get(api + "targets")
                if not t:
                    return None
                act = json.loads(t)["data"]["activeTargets"]
                return act if act and act[0]["health"] == "up" else None
            act = wait_for(target_up, 30, 0.5)
            self.assertIsNotNone(act, "target never up")

            def series():
                q = http_get(api + "query?query=vibfuse_channel_samples_fused_total")
                if not q:
                    return None
                res = json.loads(q)["data"]["result"]
                return res if len(res) == 2 else None
            res = wait_for(series, 30, 0.5)
            self.assertIsNotNone(res, "series not present")
            self.assertEqual(sorted(r["metric"]["channel"] for r in res), ["alpha", "beta"])
            self.assertEqual(res[0]["metric"]["machine"], "rig")
        finally:
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
            plog.close()

    def test_sighup_reload_valid_and_invalid(self):
        d = self.start()
        self.assertIsNotNone(d.wait_metric("vibfuse_channel_samples_fused_total"), d.logs())
        # Valid: beta's labels change (its filter is kept: labels are not filter settings) and
        # alpha's stage-1 order changes (its filter is rebuilt).
        d.write(alpha_q=3, beta_axis="x")
        d.proc.send_signal(signal.SIGHUP)
        self.assertTrue(d.wait_log("reloaded:"), d.logs())
        self.assertIn("filter state kept for: beta", d.logs())
        t = d.wait_metric("vibfuse_channel_samples_fused_total", {"channel": "beta", "axis": "x"})
        self.assertIsNotNone(t, d.logs())
        self.assertIsNone(metric(t, "vibfuse_channel_samples_fused_total",
                                 {"channel": "beta", "axis": "z"}), "old label set removed")
        self.assertEqual(metric(t, "vibfuse_config_reloads_total", {"result": "ok"}), 1.0)
        # Invalid: logged with its errors, the running configuration stays.
        d.write(raw="sources: []\nstreams: []\nchannels:\n  - name: x\n    ratoi: 3\n")
        d.proc.send_signal(signal.SIGHUP)
        self.assertTrue(d.wait_log("reload rejected"), d.logs())
        self.assertIn("channels[0].ratoi", d.logs())
        self.assertIsNone(d.proc.poll(), "daemon must keep running")
        a = metric(d.metrics(), "vibfuse_channel_samples_fused_total", {"channel": "alpha"})
        time.sleep(0.6)
        t = d.metrics()
        self.assertGreater(metric(t, "vibfuse_channel_samples_fused_total", {"channel": "alpha"}), a)
        self.assertEqual(metric(t, "vibfuse_config_reloads_total", {"result": "error"}), 1.0)

    def test_sigterm_exits_zero_within_one_second(self):
        d = self.start()
        self.assertIsNotNone(d.wait_metric("vibfuse_channel_samples_fused_total"), d.logs())
        # An idle client and a half-sent request are open on the HTTP server meanwhile: the
        # orderly stop (every destructor runs, no _Exit) must not wait for them.
        idle = socket.create_connection(("127.0.0.1", d.port))
        half = socket.create_connection(("127.0.0.1", d.port))
        half.sendall(b"GET /metrics HTTP/1.1\r\nHost: x\r\n")
        time.sleep(0.2)
        t0 = time.monotonic()
        d.proc.send_signal(signal.SIGTERM)
        rc = d.proc.wait(10)
        dt = time.monotonic() - t0
        idle.close()
        half.close()
        self.assertEqual(rc, 0, d.logs())
        self.assertLess(dt, 1.0, "took %.2f s" % dt)
        self.assertIn("stopped", d.logs())

    def test_systemd_notify_protocol(self):
        sock_path = os.path.join(self.tmp, "notify.sock")
        s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        s.bind(sock_path)
        s.settimeout(0.2)
        try:
            d = self.start(env={"NOTIFY_SOCKET": sock_path, "WATCHDOG_USEC": "400000"})
            got = []

            def recv_until(pred, timeout):
                end = time.monotonic() + timeout
                while time.monotonic() < end:
                    try:
                        got.append(s.recv(4096).decode())
                    except socket.timeout:
                        pass
                    if pred():
                        return True
                return False
            self.assertTrue(recv_until(lambda: any("READY=1" in m for m in got), 10),
                            "no READY=1: %r\n%s" % (got, d.logs()))
            ready = next(m for m in got if "READY=1" in m)
            self.assertIn("STATUS=", ready)
            self.assertRegex(ready, r"STATUS=2 channels \(\d+ degraded\), 1/1 sources running")
            # WATCHDOG_USEC=0.4 s: pings every 0.2 s, driven by the fusion heartbeat.
            self.assertTrue(recv_until(lambda: sum(m == "WATCHDOG=1" for m in got) >= 3, 3),
                            "watchdog pings: %r" % got)
            d.proc.send_signal(signal.SIGTERM)
            self.assertTrue(recv_until(lambda: any("STOPPING=1" in m for m in got), 3), got)
            self.assertEqual(d.proc.wait(10), 0)
        finally:
            s.close()

    def test_watchdog_stops_when_fusion_stalls(self):
        # The test-only hook VIBFUSE_TEST_STALL_FUSION_AFTER_S makes the fusion thread stop
        # fusing and stop bumping its heartbeat, as a stuck loop would, while the main thread,
        # the sources and /metrics keep running. WATCHDOG=1 must then stop, so systemd's
        # WatchdogSec would restart the service.
        sock_path = os.path.join(self.tmp, "notify.sock")
        s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        s.bind(sock_path)
        s.settimeout(0.1)
        got = []  # (monotonic receive time, message), appended by the reader thread
        done = threading.Event()

        def reader():
            # Read all the time: sd_notify blocks the daemon's main loop once the datagram
            # queue (net.unix.max_dgram_qlen, 10) is full, as systemd would never let happen.
            while not done.is_set():
                try:
                    got.append((time.monotonic(), s.recv(4096).decode()))
                except socket.timeout:
                    pass
        t = threading.Thread(target=reader, daemon=True)
        t.start()

        def pings(since=0.0):
            return sum(1 for ts, m in list(got) if m == "WATCHDOG=1" and ts >= since)
        try:
            d = self.start(env={"NOTIFY_SOCKET": sock_path, "WATCHDOG_USEC": "400000",
                                "VIBFUSE_TEST_STALL_FUSION_AFTER_S": "3"})
            # Before the stall: pings every 0.2 s while fusion runs.
            self.assertTrue(wait_for(lambda: pings() >= 3 or "stalling the fusion" in d.logs(),
                                     10))
            self.assertNotIn("stalling the fusion thread now", d.logs(), "stalled too early")
            self.assertGreaterEqual(pings(), 3, "no watchdog pings before the stall: %r\n%s"
                                    % (got, d.logs()))
            self.assertTrue(d.wait_metric("vibfuse_fusion_loops_total"), d.logs())
            self.assertTrue(d.wait_log("test hook: stalling the fusion thread now", 15), d.logs())
            # A pass that began before the flag may still bump the heartbeat once; allow one
            # ping interval (and scheduling slack) before requiring silence.
            time.sleep(1.0)
            quiet_from = time.monotonic()
            m0 = d.metrics()
            time.sleep(2.0)  # ten ping intervals
            m1 = d.metrics()
            self.assertEqual(pings(quiet_from), 0, "pings while fusion is stuck: %r" % got)
            self.assertIsNone(d.proc.poll(), "the process must stay up (systemd kills it)")
            # The main loop is alive (it serves fresh metrics), only fusion is stuck.
            self.assertIsNotNone(m0)
            self.assertIsNotNone(m1)
            self.assertEqual(metric(m0, "vibfuse_fusion_loops_total"),
                             metric(m1, "vibfuse_fusion_loops_total"))
            alpha = {"channel": "alpha"}
            self.assertEqual(metric(m0, "vibfuse_channel_samples_fused_total", alpha),
                             metric(m1, "vibfuse_channel_samples_fused_total", alpha))
            self.assertGreater(metric(m1, "vibfuse_channel_samples_fused_total", alpha) or 0, 0)
            # A stuck fusion thread still honours a stop.
            d.proc.send_signal(signal.SIGTERM)
            self.assertEqual(d.proc.wait(10), 0)
        finally:
            done.set()
            t.join(2)
            s.close()

    def test_check_config(self):
        root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        good = os.path.join(root, "config", "examples", "simulated.yaml")
        p = subprocess.run([VIBFUSED, "--check-config", good], capture_output=True, text=True,
                           timeout=30)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(len(p.stdout.strip().splitlines()), 1)
        self.assertIn("2 channels", p.stdout)
        bad = os.path.join(self.tmp, "bad.yaml")
        with open(bad, "w") as f:
            f.write(CONFIG.format(alpha_q=2, beta_axis="z", port=1)
                    .replace("ratio: 10\n    labels: {machine: rig, point: p1",
                             "ratio: 12\n    labels: {machine: rig, point: p1")
                    .replace("{name: b-piezo, unit: g, rate_hz: 1000}",
                             "{name: b-piezo, unit: g, rate_hz: fast}"))
        p = subprocess.run([VIBFUSED, "--check-config", bad], capture_output=True, text=True,
                           timeout=30)
        self.assertEqual(p.returncode, 1)
        lines = [l for l in p.stderr.splitlines() if l.strip()]
        self.assertTrue(any(re.match(re.escape(bad) + r":\d+:\d+: streams\[2\]\.rate_hz: ", l)
                            for l in lines), p.stderr)
        self.assertTrue(any(re.match(re.escape(bad) + r":\d+:\d+: channels\[0\]\.ratio: ", l)
                            for l in lines), p.stderr)

    def bad_config_paths(self):
        """A directory, a FIFO and a file over 16 MiB, each with the reason vibfused must name.
        (The unreadable file is covered in tests/config/load_test.cpp, which can drop root.)"""
        directory = os.path.join(self.tmp, "conf.d")
        os.mkdir(directory)
        fifo = os.path.join(self.tmp, "fifo.yaml")
        os.mkfifo(fifo)
        big = os.path.join(self.tmp, "big.yaml")
        with open(big, "w") as f:
            f.write("sources: []\n")
        os.truncate(big, 16 * 1024 * 1024 + 1)  # sparse
        return [(directory, "is a directory"), (fifo, "is a FIFO, not a regular file"),
                (big, "over the limit of 16 MiB")]

    def test_check_config_refuses_bad_paths(self):
        for path, reason in self.bad_config_paths():
            p = subprocess.run([VIBFUSED, "--check-config", path], capture_output=True,
                               text=True, timeout=30)
            self.assertEqual(p.returncode, 1, (path, p.stderr))
            lines = p.stderr.strip().splitlines()
            self.assertEqual(len(lines), 1, p.stderr)
            self.assertTrue(lines[0].startswith(path + ":"), lines[0])
            self.assertIn(reason, lines[0])

    def test_start_refuses_bad_paths(self):
        for path, reason in self.bad_config_paths():
            p = subprocess.run([VIBFUSED, "--config", path], capture_output=True, text=True,
                               timeout=30)
            self.assertEqual(p.returncode, 1, (path, p.stderr))
            lines = p.stderr.strip().splitlines()
            # The reason, then the verdict; no exception text, no abort.
            self.assertEqual(len(lines), 2, p.stderr)
            self.assertTrue(lines[0].startswith(path + ":"), lines[0])
            self.assertIn(reason, lines[0])
            self.assertIn("configuration invalid, not starting", lines[1])

    @staticmethod
    def reload_errors(d):
        return metric(d.metrics() or "", "vibfuse_config_reloads_total", {"result": "error"})

    def test_sighup_reload_of_bad_paths_keeps_running(self):
        d = self.start()
        self.assertIsNotNone(d.wait_metric("vibfuse_channel_samples_fused_total"), d.logs())
        good = d.path + ".good"
        os.rename(d.path, good)
        for n, (path, reason) in enumerate(self.bad_config_paths(), start=1):
            os.rename(path, d.path)
            d.proc.send_signal(signal.SIGHUP)
            self.assertTrue(wait_for(lambda: d.logs().count("reload rejected") == n, 10),
                            d.logs())
            self.assertIn(reason, d.logs())
            self.assertIsNone(d.proc.poll(), "daemon must keep running:\n" + d.logs())
            self.assertTrue(wait_for(lambda: self.reload_errors(d) == n, 10),
                            self.reload_errors(d))
            os.rename(d.path, path)
        alpha = {"channel": "alpha"}
        a = metric(d.metrics(), "vibfuse_channel_samples_fused_total", alpha)
        time.sleep(0.6)
        self.assertGreater(metric(d.metrics(), "vibfuse_channel_samples_fused_total", alpha), a,
                           "still fusing on the old configuration")
        self.assertNotIn("terminate called", d.logs())
        # The file back in place reloads as usual.
        os.rename(good, d.path)
        d.proc.send_signal(signal.SIGHUP)
        self.assertTrue(d.wait_log("reloaded:"), d.logs())

    @staticmethod
    def blocked(pid, sig):
        """Whether `sig` is in the process's blocked mask (/proc/PID/status, SigBlk)."""
        try:
            with open("/proc/%d/status" % pid) as f:
                for line in f:
                    if line.startswith("SigBlk:"):
                        return (int(line.split()[1], 16) >> (int(sig) - 1)) & 1 == 1
        except OSError:
            pass
        return False

    def test_early_and_unused_signals_do_not_kill(self):
        # SIGHUP and the signals vibfused has no use for, sent at the first instant the process
        # shows a signal mask (polled as fast as Python can), i.e. while it is still loading
        # its configuration: all are taken, none kills it.
        unused = (signal.SIGUSR1, signal.SIGUSR2, signal.SIGALRM)
        d = self.start()
        self.assertTrue(wait_for(lambda: self.blocked(d.proc.pid, signal.SIGHUP), 5, 0.0002),
                        d.logs())
        for s in (signal.SIGHUP,) + unused + (signal.SIGPIPE,):
            d.proc.send_signal(s)
        self.assertIsNotNone(d.wait_metric("vibfuse_channel_samples_fused_total"), d.logs())
        self.assertTrue(d.wait_log("reloaded:"), d.logs())
        for s in unused:
            self.assertTrue(d.wait_log("(signal %d) from pid" % s), d.logs())
        # And while running: each is logged as ignored, the daemon keeps fusing.
        for s in unused:
            d.proc.send_signal(s)
            self.assertTrue(wait_for(lambda: d.logs().count("(signal %d) from pid" % s) == 2,
                                     10), d.logs())
        d.proc.send_signal(signal.SIGPIPE)
        alpha = {"channel": "alpha"}
        a = metric(d.metrics(), "vibfuse_channel_samples_fused_total", alpha)
        time.sleep(0.6)
        self.assertGreater(metric(d.metrics(), "vibfuse_channel_samples_fused_total", alpha), a)
        self.assertIsNone(d.proc.poll(), d.logs())
        self.assertIn("ignored", d.logs())

    def test_early_sigterm_stops_cleanly(self):
        d = self.start()
        self.assertTrue(wait_for(lambda: self.blocked(d.proc.pid, signal.SIGTERM), 5, 0.0002),
                        d.logs())
        d.proc.send_signal(signal.SIGTERM)
        self.assertEqual(d.proc.wait(20), 0, d.logs())
        self.assertIn("stopped", d.logs())

    def test_version_and_help(self):
        p = subprocess.run([VIBFUSED, "--version"], capture_output=True, text=True, timeout=10)
        self.assertEqual(p.returncode, 0)
        self.assertRegex(p.stdout, r"^vibfused \d+\.\d+\.\d+")
        p = subprocess.run([VIBFUSED, "--help"], capture_output=True, text=True, timeout=10)
        self.assertEqual(p.returncode, 0)
        self.assertIn("--check-config", p.stdout)


if __name__ == "__main__":
    VIBFUSED = os.path.abspath(sys.argv[1])
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
