#!/usr/bin/env python3
"""Operating states from a process value read as its own low-rate stream (issue 12): the real
vibfused fuses a simulated channel and reads a "load" holding register from Debian's pymodbus
server (tests/modbus/peer_server.py) as a 10 Hz stream that no channel fuses; the channel names
it as `process_stream`, and the monitoring publisher's states follow it. The test writes the
register with a pymodbus client and reads the state from /metrics (`vibfuse_machine_state`):
full load, then part load, then, with the peer gone, unknown once the value has gone stale.
`--check-config` refuses a process stream that a channel fuses, or that does not exist, with
file:line:column.

Every wait is bounded; children are killed on the way out.

Usage: process_stream_test.py VIBFUSED [unittest args]   (Debian's python3: python3-pymodbus)
"""
import os
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

from pymodbus.client import ModbusTcpClient

from modbus_e2e_test import Peer
from vibfused_test import free_port, http_get, metric, wait_for

VIBFUSED = None
LOAD_REGISTER = 5000  # a holding register the peer leaves alone (peer_server.py: up to 5999)

CONFIG = """
sources:
  - name: sim
    type: simulated
    settings:
      speed: realtime
      block_period_s: 0.02
      channels:
        - {{piezo_stream: a-piezo, quartz_stream: a-quartz, scenario: {{name: paper-sec5, seed: 1}}}}
  - name: plc
    type: modbus
    settings:
      transport: tcp
      host: 127.0.0.1
      port: {port}
      response_timeout_s: 0.3
      reconnect_initial_s: 0.05
      reconnect_max_s: 0.2
      streams:
        - {{name: load, function: holding, address: {register}, type: uint16, poll_period_s: 0.1}}
streams:
  - {{name: a-piezo, unit: g, rate_hz: 1000}}
  - {{name: a-quartz, unit: g, rate_hz: 100}}
  - {{name: load, rate_hz: 10}}
channels:
  - name: mill
    high: a-piezo
    low: a-quartz
    ratio: 10
    {process_key}: {process_stream}
outputs:
  publishers:
    - name: monitor
      type: monitoring
      settings:
        indicators: {{shaft_speed_hz: 20, velocity_high_hz: 400}}
        alarms:
          states:
            min_dwell_s: 1
            settle_s: 0
            list:
              - {{name: full_load, min_process: 75}}
              - {{name: part_load, min_process: 10, max_process: 75}}
http: {{listen: "127.0.0.1:{metrics_port}"}}
logging: {{level: info, journal: "off"}}
"""


class ProcessStreamTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfused-process-")
        self.procs = []

    def tearDown(self):
        for p in reversed(self.procs):
            try:
                p()
            except Exception:
                pass
        shutil.rmtree(self.tmp, ignore_errors=True)

    def write_config(self, port, process_key="process_stream", process_stream="load"):
        self.metrics_port = free_port()
        path = os.path.join(self.tmp, "vibfused.yaml")
        with open(path, "w") as f:
            f.write(CONFIG.format(port=port, metrics_port=self.metrics_port,
                                  register=LOAD_REGISTER, process_key=process_key,
                                  process_stream=process_stream))
        return path

    def start_daemon(self, path):
        self.log_path = os.path.join(self.tmp, "vibfused.log")
        log = open(self.log_path, "w")
        env = {k: v for k, v in os.environ.items()
               if k not in ("NOTIFY_SOCKET", "WATCHDOG_USEC", "JOURNAL_STREAM")}
        proc = subprocess.Popen([VIBFUSED, "--config", path], stdout=log,
                                stderr=subprocess.STDOUT, env=env)

        def close():
            if proc.poll() is None:
                proc.kill()
            proc.wait(5)
            log.close()
        self.procs.append(close)

    def logs(self):
        with open(self.log_path) as f:
            return f.read()

    def state_is(self, name, timeout):
        def ok():
            t = http_get("http://127.0.0.1:%d/metrics" % self.metrics_port)
            return t if t and metric(t, "vibfuse_machine_state",
                                     {"channel": "mill", "state": name}) == 1.0 else None
        return wait_for(ok, timeout)

    def test_states_follow_the_load_register(self):
        peer = Peer(0, time.time())
        self.procs.append(peer.close)
        client = ModbusTcpClient("127.0.0.1", port=peer.port)
        self.assertTrue(client.connect())
        self.procs.append(client.close)
        self.assertFalse(client.write_register(LOAD_REGISTER, 100).isError())
        self.start_daemon(self.write_config(peer.port))

        t = self.state_is("full_load", 30)
        self.assertIsNotNone(t, "never full_load at load 100; log:\n" + self.logs())
        self.assertEqual(metric(t, "vibfuse_machine_state", {"channel": "mill",
                                                             "state": "part_load"}), 0.0)
        # Part load: the state follows after its 1 s dwell.
        self.assertFalse(client.write_register(LOAD_REGISTER, 40).isError())
        t = self.state_is("part_load", 20)
        self.assertIsNotNone(t, "never part_load at load 40; log:\n" + self.logs())
        self.assertEqual(metric(t, "vibfuse_machine_state", {"channel": "mill",
                                                             "state": "full_load"}), 0.0)
        # Below every range: unknown.
        self.assertFalse(client.write_register(LOAD_REGISTER, 5).isError())
        self.assertIsNotNone(self.state_is("unknown", 20), "never unknown at load 5")
        # Back to full load, then the PLC goes away: the last value goes stale (10 periods, at
        # least 2 s) and the state becomes unknown rather than frozen at full load.
        self.assertFalse(client.write_register(LOAD_REGISTER, 90).isError())
        self.assertIsNotNone(self.state_is("full_load", 20), "never full_load again")
        client.close()
        peer.close()
        self.assertIsNotNone(self.state_is("unknown", 20),
                             "state frozen after the process stream stopped; log:\n" + self.logs())
        self.assertIn("state channel=mill state=part_load", self.logs())

    def test_check_config_refuses_a_fused_or_missing_stream(self):
        for stream, needle in (("a-quartz", "is fused by channel 'mill'"),
                               ("nope", "no stream named 'nope'")):
            path = self.write_config(1, process_stream=stream)
            p = subprocess.run([VIBFUSED, "--check-config", path], capture_output=True,
                               text=True, timeout=30)
            self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
            self.assertIn(needle, p.stderr)
            self.assertRegex(p.stderr, r"vibfused\.yaml:\d+:\d+: channels\[0\]\.process_stream")
        p = subprocess.run([VIBFUSED, "--check-config", self.write_config(1)],
                           capture_output=True, text=True, timeout=30)
        self.assertEqual(p.returncode, 0, p.stderr)


if __name__ == "__main__":
    VIBFUSED = os.path.abspath(sys.argv[1])
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
