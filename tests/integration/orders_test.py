#!/usr/bin/env python3
"""Order tracking through the real vibfused: the simulated mine-runup rotor (a 2 -> 25 Hz run-up
through a 12.5 Hz resonance, zeta 0.05, with a keyphasor) fused, tracked by the `orders`
publisher; the run-up's Bode table is checked against the rotor's SDOF formula, and the tacho of a
second channel stops: its speed metric reads 0 (never NaN), its state lost, and the monitoring
publisher raises the tacho_lost sensor-health alarm.

Usage: orders_test.py VIBFUSED [unittest args]
"""
import glob
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import vibfused_test as vt  # noqa: E402

CONFIG = """
sources:
  - name: sim
    type: simulated
    settings:
      speed: max
      block_period_s: 0.02
      channels:
        - {{piezo_stream: p1, quartz_stream: q1, tacho_stream: kp1,
           scenario: {{name: mine-runup, seed: 3, ramp_s: {ramp}}}}}
        - {{piezo_stream: p2, quartz_stream: q2, tacho_stream: kp2,
           scenario: {{name: mine-runup, seed: 4, ramp_s: {ramp}, tacho_loss_after_s: 8}}}}
streams:
  - {{name: p1, rate_hz: 25600, queue_blocks: 256}}
  - {{name: q1, rate_hz: 200}}
  - {{name: kp1, rate_hz: 25600, kind: pulses, tacho: {{pulses_per_rev: 1}}}}
  - {{name: p2, rate_hz: 25600, queue_blocks: 256}}
  - {{name: q2, rate_hz: 200}}
  - {{name: kp2, rate_hz: 25600, kind: pulses, tacho: {{pulses_per_rev: 1, timeout_s: 2}}}}
channels:
  - name: fan
    high: p1
    low: q1
    ratio: 128
    tacho: kp1
    labels: {{machine: fan1}}
    fusion: {{drift: {{quartz_corner_hz: 50, observation_var: 9.09e-4}},
              denoise: {{measurement_var: 9.0e-4}}}}
  - name: pump
    high: p2
    low: q2
    ratio: 128
    tacho: kp2
    labels: {{machine: pump1}}
    fusion: {{drift: {{quartz_corner_hz: 50, observation_var: 9.09e-4}},
              denoise: {{measurement_var: 9.0e-4}}}}
outputs:
  publishers:
    - name: orders
      type: orders
      queue_blocks: 4096
      settings:
        dir: {dir}
        tracking: {{orders: [1, 2]}}
        transient: {{low_hz: 3, high_hz: 24, direction: run_up}}
    - name: monitoring
      type: monitoring
      queue_blocks: 4096
      settings:
        indicators: {{shaft_speed_hz: 12, speed_search: {{tolerance: 0.5}}}}
http: {{listen: "127.0.0.1:{port}"}}
logging: {{level: info, journal: "off"}}
"""

RAMP_S = 40.0


def rotor(f):
    """The mine-runup rotor's 1x acceleration (amplitude m/s^2, lag degrees): SDOF formula."""
    fn, zeta, peak, beta = 12.5, 0.05, 2.0, 30.0
    r = f / fn
    d = math.hypot(1 - r * r, 2 * zeta * r)
    lag = (beta + math.degrees(math.atan2(2 * zeta * r, 1 - r * r)) + 180.0) % 360.0
    return 2 * zeta * peak * r ** 4 / d, lag


class OrdersTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfused-orders-")
        self.out = os.path.join(self.tmp, "transients")
        self.d = None

    def tearDown(self):
        if self.d:
            self.d.close()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_run_up_bode_and_lost_tacho(self):
        port = vt.free_port()
        self.d = vt.Daemon(self.tmp, raw=CONFIG.format(ramp=RAMP_S, dir=self.out, port=port))
        self.d.port = port
        found = vt.wait_for(lambda: glob.glob(os.path.join(self.out, "fan-run_up-*.json")), 75, 0.5)
        self.assertTrue(found, "no run-up table; log:\n" + self.d.logs()[-4000:])
        with open(found[0]) as f:
            table = json.load(f)
        self.assertTrue(os.path.exists(found[0][:-5] + ".csv"))
        self.assertEqual(table["direction"], "run_up")
        rows = table["rows"]
        self.assertGreater(len(rows), 300)
        # The critical speed of 1x within 1 % of the mode's 12.5 Hz.
        ones = [r for r in table["resonances"] if r["order"] == 1]
        self.assertEqual(len(ones), 1, table["resonances"])
        # 2x holds only the floor of mine's other content: no resonance may be made of it.
        self.assertEqual(len(table["resonances"]), 1, table["resonances"])
        self.assertAlmostEqual(ones[0]["critical_speed_hz"], 12.5, delta=0.125)
        # The 1x curve within 3 % of the formula and its phase within 5 degrees where it stands
        # clear of the rest of mine's content: its bearing impacts (a 6.1 Hz train) and noise
        # leave a floor of about 0.003 m/s^2 in every order bin (see the 2x column, or
        # docs/img/bode-runup.png), which alone is 3 % of a 0.1 m/s^2 line: so rows whose 1x is
        # above 0.2 m/s^2 (from 10 Hz up), where the floor is worth at most 1.5 %.
        worst_amp = worst_phase = 0.0
        worst_at = None
        for r in rows:
            amp, lag = rotor(r["speed_hz"])
            if amp < 0.2:
                continue
            if abs(r["amplitude_m_s2"][0] / amp - 1) > worst_amp:
                worst_at = (r["speed_hz"], r["amplitude_m_s2"][0], amp)
            worst_amp = max(worst_amp, abs(r["amplitude_m_s2"][0] / amp - 1))
            dph = (r["phase_deg"][0] - lag + 180.0) % 360.0 - 180.0
            worst_phase = max(worst_phase, abs(dph))
        print("worst 1x amplitude error %.4f, phase error %.2f deg, critical %.4f Hz" %
              (worst_amp, worst_phase, ones[0]["critical_speed_hz"]), worst_at)
        self.assertLess(worst_amp, 0.03)
        self.assertLess(worst_phase, 5.0)

        text = self.d.metrics()
        self.assertIsNotNone(text)
        fan = {"channel": "fan", "machine": "fan1"}
        speed = vt.metric(text, "vibfuse_shaft_speed_hz", dict(fan, source="tacho"))
        self.assertIsNotNone(speed, text)
        self.assertGreater(speed, 1.5)
        self.assertLessEqual(speed, 25.5)
        self.assertGreater(vt.metric(text, "vibfuse_order_amplitude_meters_per_second_squared", dict(fan, order="1")), 0)
        self.assertEqual(vt.metric(text, "vibfuse_transient_files_total", {"result": "ok"}), 1.0)
        self.assertAlmostEqual(vt.metric(text, "vibfuse_critical_speed_hz", dict(fan, order="1")),
                               12.5, delta=0.125)
        # The pump's tacho stopped at 8 s: lost, speed 0 (not NaN), the health alarm up, and the
        # monitoring publisher measures the speed from the spectrum again.
        pump = {"channel": "pump"}
        self.assertEqual(vt.metric(text, "vibfuse_tacho_state", dict(pump, state="lost")), 1.0)
        self.assertEqual(vt.metric(text, "vibfuse_shaft_speed_hz", dict(pump, source="tacho")), 0.0)
        self.assertEqual(vt.metric(text, "vibfuse_tacho_lost_total", {"stream": "kp2"}), 1.0)
        self.assertGreater(vt.metric(text, "vibfuse_alarm_state", dict(pump, alarm="tacho_lost")), 0)
        self.assertEqual(vt.metric(text, "vibfuse_alarm_state", dict(fan, alarm="tacho_lost")), 0)
        # None of the tacho and order series is NaN (the monitoring publisher's own
        # vibfuse_shaft_speed_hz without `source` is speed_search's, NaN when it finds no line).
        tacho_lines = [l for l in text.splitlines()
                       if l.startswith(("vibfuse_order_", "vibfuse_tacho", "vibfuse_critical"))
                       or (l.startswith("vibfuse_shaft_speed_hz") and 'source="tacho"' in l)]
        self.assertGreater(len(tacho_lines), 10)
        for line in tacho_lines:
            self.assertNotIn("nan", line.lower().split()[-1], line)
        promtool = shutil.which("promtool")
        if promtool:  # the lint of every series, the new ones included
            p = subprocess.run([promtool, "check", "metrics"], input=text, capture_output=True,
                               text=True, timeout=30)
            self.assertEqual(p.returncode, 0, p.stdout + p.stderr)


if __name__ == "__main__":
    vt.VIBFUSED = os.path.abspath(sys.argv[1])
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
