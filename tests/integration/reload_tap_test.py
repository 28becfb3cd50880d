#!/usr/bin/env python3
"""Twenty SIGHUP reloads seen from outside (issue 15): a real vibfuse-tap stays connected to the
stream publisher and a continuous recorder keeps writing while vibfused reloads twenty times, half
with the file unchanged and half with channel alpha's drift order edited (alpha's filter is
rebuilt; beta, both sources and every publisher are kept). Afterwards the tap's CSV holds every
sample index of both channels with no gap and no repeat from its first row to its last, over one
connection; the recordings of each channel join end to end (file N+1 starts at the index where
file N ended) and cover the tap's whole span; and the daemon counted 20 reloads ok.
(A change to the channel table itself, a channel added, removed, renamed or relabelled, restarts
every publisher: docs/operations.md says so; not tested here.)
argv: vibfused vibfuse-tap."""

import csv
import glob
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vibfused_test as vt  # noqa: E402  (Daemon, free_port, wait_for, metric)

RELOADS = 20

CONFIG = """
sources:
  - name: sim
    type: simulated
    settings:
      speed: realtime
      channels:
        - {{piezo_stream: a-piezo, quartz_stream: a-quartz, scenario: {{name: paper-sec5, seed: 1}}}}
        - {{piezo_stream: b-piezo, quartz_stream: b-quartz, scenario: {{name: paper-sec5, seed: 2}}}}
streams:
  - {{name: a-piezo, unit: g, rate_hz: 1000}}
  - {{name: a-quartz, unit: g, rate_hz: 100}}
  - {{name: b-piezo, unit: g, rate_hz: 1000}}
  - {{name: b-quartz, unit: g, rate_hz: 100}}
channels:
  - {{name: alpha, high: a-piezo, low: a-quartz, ratio: 10,
      labels: {{machine: rig, point: p1, axis: z}}, fusion: {{drift: {{order_q: {alpha_q}}}}}}}
  - {{name: beta, high: b-piezo, low: b-quartz, ratio: 10,
      labels: {{machine: rig, point: p2, axis: z}}}}
outputs:
  publishers:
    - {{name: waveforms, type: stream, settings: {{listen: "127.0.0.1:0"}}}}
    - {{name: rec, type: recorder, settings: {{dir: {rec_dir}, continuous: true}}}}
http: {{listen: "127.0.0.1:{port}"}}
logging: {{level: info, journal: "off"}}
"""


def wav_samples(path):
    """Float32 samples in a WAV file: the data chunk's size over 4 (the recorder's own format)."""
    with open(path, "rb") as f:
        data = f.read()
    i = 12
    while i + 8 <= len(data):
        tag, size = data[i:i + 4], struct.unpack("<I", data[i + 4:i + 8])[0]
        if tag == b"data":
            return min(size, len(data) - i - 8) // 4
        i += 8 + size + (size & 1)
    raise AssertionError("no data chunk in " + path)


class ReloadTapTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfuse-reload-")
        self.rec_dir = os.path.join(self.tmp, "rec")
        self.port = vt.free_port()
        self.d = vt.Daemon(self.tmp, raw=self.config(2))
        self.d.port = self.port
        self.tap = None

    def tearDown(self):
        if self.tap is not None and self.tap.poll() is None:
            self.tap.kill()
            self.tap.wait(5)
        self.d.close()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def config(self, alpha_q):
        return CONFIG.format(alpha_q=alpha_q, rec_dir=self.rec_dir, port=self.port)

    def logs(self):
        return self.d.logs()

    def test_twenty_reloads_keep_the_tap_and_the_recordings_continuous(self):
        m = vt.wait_for(lambda: re.search(r"stream: listening on [^:]+:(\d+)", self.logs()), 15)
        self.assertIsNotNone(m, self.logs())
        csv_path = os.path.join(self.tmp, "tap.csv")
        tap_err = open(os.path.join(self.tmp, "tap.err"), "w")
        self.tap = subprocess.Popen([TAP, "--connect", "127.0.0.1:" + m.group(1), "--csv",
                                     csv_path], stdout=tap_err, stderr=subprocess.STDOUT)
        self.assertTrue(vt.wait_for(lambda: os.path.exists(csv_path) and
                                    os.path.getsize(csv_path) > 4096, 15), self.logs())
        order_q = 2
        for k in range(RELOADS):
            if k % 2 == 1:  # odd reloads rebuild alpha's filter, even ones change nothing
                order_q = 5 - order_q
            self.d.write(raw=self.config(order_q))
            before = self.logs().count("reloaded:")
            self.d.proc.send_signal(signal.SIGHUP)
            self.assertTrue(vt.wait_for(lambda: self.logs().count("reloaded:") > before, 10),
                            self.logs())
            time.sleep(0.15)
        time.sleep(0.5)  # blocks of the last reload's second reach the tap and the files
        tap_err.flush()
        with open(tap_err.name) as f:
            tap_said = f.read()
        self.assertIsNone(self.tap.poll(), "the tap was disconnected: " + tap_said + self.logs())
        self.tap.send_signal(signal.SIGINT)
        self.tap.wait(10)
        tap_err.close()
        metrics = self.d.metrics()
        self.assertEqual(vt.metric(metrics, "vibfuse_config_reloads_total", {"result": "ok"}),
                         float(RELOADS), self.logs())
        self.d.proc.send_signal(signal.SIGTERM)
        self.assertEqual(self.d.proc.wait(15), 0, self.logs())
        self.assertEqual(self.logs().count("stream: client"), 1,
                         "one connection, never a reconnect:\n" + self.logs())

        rows = {}
        with open(csv_path) as f:
            for r in csv.reader(f):
                if r and r[0] in ("alpha", "beta"):
                    rows.setdefault(r[0], []).append(int(r[1]))
        for ch in ("alpha", "beta"):
            idx = rows.get(ch, [])
            self.assertGreater(len(idx), 3000, ch)  # > 3 s at 1 kHz, across all the reloads
            gaps = [(a, b) for a, b in zip(idx, idx[1:]) if b != a + 1]
            self.assertEqual(gaps, [], "tap indices of %s not continuous" % ch)

            files = []
            for w in glob.glob(os.path.join(self.rec_dir, ch + "-*.wav")):
                first = int(re.search(r"-(\d+)\.wav$", w).group(1))
                files.append((first, wav_samples(w)))
            files.sort()
            self.assertTrue(files, "no recording of " + ch)
            for (f0, n0), (f1, _) in zip(files, files[1:]):
                self.assertEqual(f0 + n0, f1, "recordings of %s do not join: %s" % (ch, files))
            first, last = files[0][0], files[-1][0] + files[-1][1]
            self.assertLessEqual(first, idx[0], ch)
            self.assertGreaterEqual(last, idx[-1] + 1, ch)


if __name__ == "__main__":
    vt.VIBFUSED, TAP = os.path.abspath(sys.argv[1]), sys.argv[2]
    unittest.main(argv=[sys.argv[0]] + sys.argv[3:], verbosity=2)
