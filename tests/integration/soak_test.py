#!/usr/bin/env python3
"""`vibfuse-bench soak` (bench/commands/soak.cpp, issue 15): a short soak at the lowest rate
`mine` allows gives real measurements (one sample per period with every block of every channel
in it, a resident set, open fds, recordings deleted by retention), and a check that cannot hold
makes the command fail. The 30-day figures themselves are in bench/RESULTS.md ("Soak").

Usage: soak_test.py VIBFUSE_BENCH [unittest args]
"""
import json
import os
import subprocess
import sys
import unittest

VIBFUSE_BENCH = None

# 30 simulated minutes of 2 channels at 10.24 kHz, sampled every 7.5 minutes, the first period
# warm-up; a capture per channel every 7.5 minutes and a 4 MiB continuous budget (1 MiB files),
# so retention has to delete: 2 x 10240 x 4 B x 1800 s = 141 MiB are recorded. The sources run
# at 150x real time (12 s of wall time), not at max: at max speed on a quiet machine they made
# 23 000 blocks/s, and whether the monitoring publisher then kept up with them (its ring holds
# 0.2 s of that) depended on what else ran: 0 to 3 184 dropped blocks in runs of the same binary,
# which the `complete` check rightly fails. 150x is about a quarter of that machine's max.
HOURS = 0.5
PERIOD_S = 450
SHORT = ["soak", "--hours", str(HOURS), "--rate", "10240", "--speed", "150",
         "--period-s", str(PERIOD_S),
         "--warmup-s", str(PERIOD_S), "--capture-interval-s", str(PERIOD_S), "--rotate-bytes",
         "1048576", "--retention-bytes", "4194304", "--event-retention-bytes", "1048576",
         "--json"]


def soak(*extra):
    p = subprocess.run([VIBFUSE_BENCH, *SHORT, *extra], capture_output=True, text=True,
                       timeout=100)
    return p, (json.loads(p.stdout) if p.stdout.strip().startswith("{") else None)


class SoakTest(unittest.TestCase):
    def test_short_soak_measures_and_passes(self):
        p, j = soak()
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assertTrue(j["ok"])
        periods = int(HOURS * 3600 // PERIOD_S)
        self.assertEqual(len(j["samples"]), periods)
        self.assertEqual(j["signal_s"], periods * PERIOD_S)
        # Every sample fused and seen by the probe, period by period.
        self.assertGreaterEqual(j["fused_samples"], periods * j["expected_samples_per_period"])
        for s in j["samples"]:
            self.assertEqual(s["fused_samples"], j["expected_samples_per_period"], s)
            self.assertGreaterEqual(s["blocks"], s["fused_samples"] / 512, s)
            self.assertGreater(s["rss_bytes"], 10 * 1024 * 1024, s)
            self.assertGreater(s["fds"], 3, s)
            # The drift estimate tracks the scenario's drift (0.05 .. 0.85 m/s^2) to well below
            # its size, but is not the truth itself: an error of exactly 0 would be a bug.
            self.assertGreater(s["drift_rms_m_s2"], 0.0, s)
            self.assertLess(s["drift_max_m_s2"], 0.2, s)
            self.assertGreater(s["continuous_bytes"], 0, s)
            self.assertLessEqual(s["continuous_bytes_max"], 4194304 + 1048576, s)
        # Retention deleted: far more was recorded than the budget holds.
        self.assertGreater(j["recorded_bytes"], 20 * 4194304)
        # Interval captures were written (one per channel per period; the recorder announces one
        # once its 3 s after the trigger are on disk, so the newest may come after the last
        # sample) and their budget held (checks below).
        self.assertGreaterEqual(j["samples"][-1]["captures"], 2 * (periods - 2))
        self.assertGreater(j["samples"][-1]["event_bytes"], 0)
        self.assertEqual(j["vibration_alarms"] + j["health_alarms"], 0)
        self.assertEqual(j["publisher_ring_drops"], 0)
        for name, c in j["checks"].items():
            self.assertTrue(c["ok"], (name, c))

    def test_a_check_that_cannot_hold_fails_the_run(self):
        # No estimate is within 1e-9 m/s^2 of the true drift: the drift check must fail, exit 1,
        # while the other checks still pass (the failure is the drift's, not a broken run).
        p, j = soak("--drift-max-m-s2", "1e-9")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertFalse(j["ok"])
        self.assertFalse(j["checks"]["drift"]["ok"])
        self.assertGreater(j["checks"]["drift"]["value"], 1e-9)
        for name in ("complete", "rss", "fds", "false_alarms", "disk_continuous", "disk_events"):
            self.assertTrue(j["checks"][name]["ok"], (name, j["checks"][name]))

    def test_impossible_tolerances_are_refused(self):
        for argv, needle in ((["--rss-tolerance-mib", "0"], "--rss-tolerance-mib"),
                             (["--rate", "8000"], "--rate"),
                             (["--days", "1", "--hours", "2"], "excludes")):
            p = subprocess.run([VIBFUSE_BENCH, "soak", *argv], capture_output=True, text=True,
                               timeout=30)
            self.assertEqual(p.returncode, 2, (argv, p.stderr))
            self.assertIn(needle, p.stderr, argv)


if __name__ == "__main__":
    VIBFUSE_BENCH = os.path.abspath(sys.argv[1])
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
