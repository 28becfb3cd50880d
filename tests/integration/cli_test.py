#!/usr/bin/env python3
"""The command lines of vibfused, vibfuse-tap and vibfuse-bench (CLI11): the options the docs
use still work, and what used to be dropped or overridden silently is now a usage error (exit 2)
naming the option. No server is needed: every refusal comes before a connection is tried.

Usage: cli_test.py VIBFUSED VIBFUSE_TAP VIBFUSE_BENCH [unittest args]
"""
import os
import subprocess
import sys
import tempfile
import unittest

VIBFUSED = VIBFUSE_TAP = VIBFUSE_BENCH = None


def run(*argv, timeout=60):
    return subprocess.run(list(argv), capture_output=True, text=True, timeout=timeout)


class CliTest(unittest.TestCase):
    def test_tap_stats_with_csv_or_wav_is_refused(self):
        # Before: --stats was accepted and silently replaced by the CSV or WAV mode.
        for other in (["--csv", "-"], ["--wav", "/tmp/x-"]):
            p = run(VIBFUSE_TAP, "--stats", *other)
            self.assertEqual(p.returncode, 2, p.stderr)
            self.assertIn("--stats", p.stderr)
            self.assertIn("excludes", p.stderr)
        # Alone it still parses: it goes on to connect (and fails there, exit 1, not 2).
        p = run(VIBFUSE_TAP, "--stats", "--connect", "127.0.0.1:1", "--duration-s", "1")
        self.assertEqual(p.returncode, 1, p.stderr)

    def test_tap_usage_errors(self):
        for argv, needle in ((["--blocks"], "--blocks"), (["--duration-s", "abc"], "--duration-s"),
                             (["--bogus"], "--bogus"), (["--blocks=-3"], "--blocks")):
            p = run(VIBFUSE_TAP, *argv)
            self.assertEqual(p.returncode, 2, (argv, p.stderr))
            self.assertIn(needle, p.stderr, argv)
        p = run(VIBFUSE_TAP, "--help")
        self.assertEqual(p.returncode, 0)
        for opt in ("--connect", "--channel", "--list", "--csv", "--wav", "--stats",
                    "--duration-s", "--blocks"):
            self.assertIn(opt, p.stdout)

    def test_tap_connect_wants_host_port(self):
        p = run(VIBFUSE_TAP, "--connect", "nohost")
        self.assertEqual(p.returncode, 2)
        self.assertIn("HOST:PORT", p.stderr)

    def test_bench_daemon_trailing_option_is_not_dropped(self):
        # Before: options were read in pairs, so a trailing one could be lost without a word.
        p = run(VIBFUSE_BENCH, "daemon", "--channels", "1", "--rate", "1000", "--seconds")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("--seconds", p.stderr)
        # The last option, with its value, takes effect (the report names the speed and length).
        p = run(VIBFUSE_BENCH, "daemon", "--channels", "1", "--rate", "25600", "--seconds", "0.5",
                "--speed", "max", timeout=120)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("1 channels x 25600 Hz", p.stdout)
        self.assertIn("0.5 s of signal, speed max", p.stdout)

    def test_bench_subcommands_refuse_bad_options(self):
        cases = (
            (["daemon", "--channels", "two"], "--channels"),
            (["daemon", "--publishers", "everything"], "--publishers"),
            (["daemon", "--frobnicate", "1"], "--frobnicate"),
            (["paper", "--seeds", "0"], "--seeds"),
            (["paper", "--vibfuse-observation", "both"], "--vibfuse-observation"),
            (["response", "--points", "1"], "--points"),
            (["noise-floor", "--duration", "10"], "--duration"),
            (["indicators", "--fs"], "--fs"),
            (["acquisition", "--scale"], "--scale"),
            # Hand parsers before: an unknown option was std::stol'd (an uncaught exception)
            # or ignored; now each refuses it by name, and a bad number too.
            (["can", "--fast"], "--fast"),
            (["can", "many"], "frames"),
            (["modbus", "--rounds", "0"], "--rounds"),
            (["modbus-poll", "--verbose"], "--verbose"),
            (["mqtt-fleet", "--brokers", "2"], "--brokers"),
            (["mqtt-fleet", "10", "16", "5", "64", "extra"], "extra"),
            (["waveforms", "--clients", "x"], "--clients"),
        )
        for argv, needle in cases:
            p = run(VIBFUSE_BENCH, *argv)
            self.assertEqual(p.returncode, 2, (argv, p.stderr))
            self.assertIn(needle, p.stderr, argv)
        p = run(VIBFUSE_BENCH)
        self.assertEqual(p.returncode, 0)
        self.assertIn("daemon", p.stderr)
        p = run(VIBFUSE_BENCH, "no-such-command")
        self.assertEqual(p.returncode, 2)

    def test_vibfused_one_action_per_run(self):
        with tempfile.TemporaryDirectory() as d:
            cfg = os.path.join(d, "c.yaml")
            with open(cfg, "w") as f:
                f.write("sources: []\n")
            # Before: --check-config silently won over --config.
            p = run(VIBFUSED, "--config", cfg, "--check-config", cfg)
            self.assertEqual(p.returncode, 2, p.stderr)
            self.assertIn("excludes", p.stderr)
        for argv, needle in ((["--config"], "--config"), (["--bogus"], "--bogus"),
                             ([], "--config")):
            p = run(VIBFUSED, *argv)
            self.assertEqual(p.returncode, 2, (argv, p.stderr))
            self.assertIn(needle, p.stderr, argv)
        p = run(VIBFUSED, "--help")
        self.assertEqual(p.returncode, 0)
        for opt in ("--config", "--check-config", "--config-reference", "--version", "SIGHUP"):
            self.assertIn(opt, p.stdout)
        p = run(VIBFUSED, "--config-reference")
        self.assertEqual(p.returncode, 0)
        self.assertIn("publisher type `recorder`", p.stdout)


if __name__ == "__main__":
    VIBFUSED, VIBFUSE_TAP, VIBFUSE_BENCH = (os.path.abspath(a) for a in sys.argv[1:4])
    unittest.main(argv=[sys.argv[0]] + sys.argv[4:], verbosity=2)
