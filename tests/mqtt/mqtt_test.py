#!/usr/bin/env python3
"""The mqtt publisher of the real vibfused against a real broker (Debian mosquitto, started here
on a free loopback port with a temporary config) and a python3-paho-mqtt subscriber: delivery
that decodes to the values in /metrics and the recorder's capture file, a broker outage with no
sequence gap, kill -9 of the daemon while the broker is down, the spool limit, TLS with a CA made
here with openssl, and a wrong password / unknown host. Every wait is bounded; every child is
killed on the way out.

One file for the six cases (over 400 lines) because they share the broker, subscriber and
daemon helpers, as tests/integration/vibfused_test.py does.

Usage: mqtt_test.py VIBFUSED [unittest args]   (ctest runs one test per invocation)
"""
import json
import pwd
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.request

import paho.mqtt.client as mqtt

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
from vibfused_test import free_port, http_get, wait_for  # noqa: E402
from vibfused_test import metric as first_sample  # noqa: E402


def metric(text, name, labels=None):
    """First sample of `name` with `labels`; None also when the scrape failed (text None)."""
    return first_sample(text or "", name, labels)

VIBFUSED = None
MOSQUITTO = shutil.which("mosquitto") or "/usr/sbin/mosquitto"

CONFIG = """
sources:
  - name: sim
    type: simulated
    settings:
      speed: realtime
      block_period_s: 0.02
      duration_s: {duration}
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
    labels: {{machine: rig, point: p1}}
    fusion: {{denoise: {{signal_bandwidth_hz: 200}}}}
  - name: beta
    high: b-piezo
    low: b-quartz
    ratio: 10
    labels: {{machine: rig, point: p2}}
    fusion: {{denoise: {{signal_bandwidth_hz: 200}}}}
outputs:
  publishers:
    - name: monitor
      type: monitoring
      settings:
        indicators: {{velocity_high_hz: 400, envelope: {{enabled: false}}}}
        alarms:
          rules: [{{indicator: acceleration_rms_m_s2, alert: 1.0, on_delay_s: 0}}]
          health: {{stall_timeout_s: 1.0, drift_max_m_s2: 1.0e6, innovation_gate_m_s2: 1.0e6}}
    - name: rec
      type: recorder
      settings: {{dir: "{tmp}/rec", continuous: false, event_pre_s: 1.0, event_post_s: 1.0,
                 event_on_alarm: alert}}
    - name: uplink
      type: mqtt
      settings:
        host: {host}
        port: {mqtt_port}
        site: testmine
        gateway: gw1
        period_s: {period}
        reconnect_min_s: 0.5
        reconnect_max_s: 2
        max_message_bytes: 4096
        spool_dir: "{tmp}/spool"
        spool_max_bytes: {spool_bytes}
        fsync: never
{extra}
http: {{listen: "127.0.0.1:{http_port}"}}
logging: {{level: info, journal: "off"}}
"""


# docs/metrics.md's rename table, for the fixed indicators: family -> (indicator, units per base).
INDICATOR_FAMILIES = {
    "vibfuse_acceleration_rms_meters_per_second_squared": ("acceleration_rms_m_s2", 1.0),
    "vibfuse_acceleration_peak_meters_per_second_squared": ("acceleration_peak_m_s2", 1.0),
    "vibfuse_acceleration_peak_to_peak_meters_per_second_squared": ("acceleration_pk2pk_m_s2", 1.0),
    "vibfuse_crest_factor_ratio": ("crest_factor", 1.0),
    "vibfuse_kurtosis_ratio": ("kurtosis", 1.0),
    "vibfuse_velocity_rms_meters_per_second": ("velocity_rms_mm_s", 1e3),
    "vibfuse_velocity_peak_meters_per_second": ("velocity_peak_mm_s", 1e3),
    "vibfuse_displacement_peak_to_peak_meters": ("displacement_pk2pk_um", 1e6),
    "vibfuse_envelope_rms_meters_per_second_squared": ("envelope_rms_m_s2", 1.0),
}


def samples(text, name):
    """Every sample of `name`: list of (labels dict, value)."""
    out = []
    for line in (text or "").splitlines():
        if line.startswith("#"):
            continue
        m = re.match(r"^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})?\s+(\S+)", line)
        if not m or m.group(1) != name:
            continue
        labels = dict(re.findall(r'([a-zA-Z_][a-zA-Z0-9_]*)="([^"]*)"', m.group(2) or ""))
        out.append((labels, float(m.group(3))))
    return out


class Broker:
    """A mosquitto process on a temporary config. Its persistence keeps the subscriber's
    session across a stop (SIGTERM) and restart, so what the daemon sends while the subscriber
    reconnects is queued for it."""

    def __init__(self, tmp, port=None, extra="", listener_extra=""):
        self.tmp = tmp
        self.port = port or free_port()
        self.conf = os.path.join(tmp, "mosquitto.conf")
        os.makedirs(os.path.join(tmp, "mosq-db"), exist_ok=True)
        with open(self.conf, "w") as f:
            # As root, mosquitto drops to user "mosquitto", which cannot read our 0700 temp dir.
            f.write("user %s\n" % pwd.getpwuid(os.getuid()).pw_name)
            f.write("per_listener_settings false\n")
            f.write("listener %d 127.0.0.1\n%s\n" % (self.port, listener_extra))
            f.write(extra or "allow_anonymous true\n")
            f.write("persistence true\npersistence_location %s/\n" % os.path.join(tmp, "mosq-db"))
            f.write("autosave_interval 1\nmax_queued_messages 0\nmax_inflight_messages 0\n")
            f.write("log_dest file %s\nlog_type error\nlog_type warning\nlog_type notice\n"
                    % os.path.join(tmp, "mosquitto.log"))
        self.proc = None
        self.start()

    def start(self):
        self.proc = subprocess.Popen([MOSQUITTO, "-c", self.conf], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)

        def up():
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return True
            except OSError:
                return False
        if not wait_for(up, 10):
            self.proc.kill()
            self.proc.wait(5)
            raise RuntimeError("mosquitto did not listen on %d" % self.port)

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.proc = None


class Subscriber:
    """A paho client with a persistent session on vibfuse/#; records (topic, payload) in
    arrival order."""

    def __init__(self, port, tls_ca=None, user=None):
        self.messages = []
        self.lock = threading.Lock()
        self.c = mqtt.Client(client_id="vibfuse-test-sub-%d" % os.getpid(), clean_session=False)
        if tls_ca:
            self.c.tls_set(ca_certs=tls_ca)
        if user:
            self.c.username_pw_set(*user)
        self.c.on_connect = lambda c, u, f, rc: c.subscribe("vibfuse/#", qos=1)
        self.c.on_message = self._on_message
        self.c.reconnect_delay_set(min_delay=0.1, max_delay=0.5)
        self.c.connect("localhost" if tls_ca else "127.0.0.1", port, keepalive=10)
        self.c.loop_start()

    def _on_message(self, c, u, m):
        with self.lock:
            self.messages.append((m.topic, bytes(m.payload)))

    def snapshot(self):
        with self.lock:
            return list(self.messages)

    def close(self):
        self.c.loop_stop()
        self.c.disconnect()


def decode(topic, payload):
    """(header dict, float32 samples or None) of one message."""
    if topic.endswith("/capture"):
        n = struct.unpack(">I", payload[:4])[0]
        head = json.loads(payload[4:4 + n])
        data = payload[4 + n:]
        return head, list(struct.unpack("<%df" % (len(data) // 4), data))
    if topic.endswith("/status"):
        return json.loads(payload), None
    return json.loads(payload), None


def by_topic(messages):
    """topic -> list of seq in arrival order (status messages left out)."""
    out = {}
    for t, p in messages:
        if t.endswith("/status"):
            continue
        out.setdefault(t, []).append(decode(t, p)[0]["seq"])
    return out


class Daemon:
    def __init__(self, tmp, host="127.0.0.1", mqtt_port=1883, period=0.25, duration=0,
                 spool_bytes=16777216, extra=""):
        self.tmp = tmp
        self.port = free_port()
        self.path = os.path.join(tmp, "vibfused.yaml")
        with open(self.path, "w") as f:
            f.write(CONFIG.format(tmp=tmp, host=host, mqtt_port=mqtt_port, period=period,
                                  duration=duration, spool_bytes=spool_bytes, extra=extra,
                                  http_port=self.port))
        self.log_path = os.path.join(tmp, "vibfused-%d.log" % time.monotonic_ns())
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen([VIBFUSED, "--config", self.path], stdout=self.log,
                                     stderr=subprocess.STDOUT)

    def metrics(self):
        return http_get("http://127.0.0.1:%d/metrics" % self.port)

    def value(self, name, labels=None):
        return metric(self.metrics(), name, labels)

    def logs(self):
        self.log.flush()
        with open(self.log_path) as f:
            return f.read()

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(5)

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()


class MqttTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfuse-mqtt-test-")
        self.children = []

    def tearDown(self):
        for c in reversed(self.children):
            try:
                c.close() if not isinstance(c, Broker) else c.stop()
            except Exception:
                pass
        shutil.rmtree(self.tmp, ignore_errors=True)

    def keep(self, c):
        self.children.append(c)
        return c

    def running(self, acked=10, **daemon_kw):
        """Broker, subscriber and a daemon that has had `acked` messages acknowledged."""
        broker = self.keep(Broker(self.tmp))
        sub = self.keep(Subscriber(broker.port))
        d = self.keep(Daemon(self.tmp, mqtt_port=broker.port, **daemon_kw))
        ok = lambda: (d.value("vibfuse_mqtt_acknowledged_messages_total") or 0) > acked
        self.assertTrue(wait_for(ok, 15), d.logs())
        return broker, sub, d

    def assert_no_gap_in_order(self, seqs_by_topic):
        """Per topic: sequence numbers 1..max all present; first arrivals strictly increasing
        (duplicates after a reconnect are allowed and dropped by their number)."""
        for topic, seqs in seqs_by_topic.items():
            seen = set()
            first = []
            for s in seqs:
                if s not in seen:
                    seen.add(s)
                    first.append(s)
            self.assertEqual(first, sorted(first), "order broken on " + topic)
            self.assertEqual(seen, set(range(1, max(seen) + 1)), "gap on " + topic)

    def test_delivery_decodes_to_published_values(self):
        broker = self.keep(Broker(self.tmp))
        sub = self.keep(Subscriber(broker.port))
        d = self.keep(Daemon(self.tmp, mqtt_port=broker.port, duration=4))
        # The source stops after 3 s of signal: indicators freeze, the stall alarm rises, the
        # capture is written; everything must then be acknowledged.
        def settled():
            t = d.metrics()
            return (t and metric(t, "vibfuse_mqtt_messages_total", {"kind": "capture"}) and
                    metric(t, "vibfuse_alarm_state", {"channel": "alpha", "alarm": "stream_stalled"}) == 1
                    and metric(t, "vibfuse_mqtt_queued_messages") == 0 and t)
        self.assertTrue(wait_for(settled, 30), d.logs())
        time.sleep(1.0)  # two more indicator periods at the frozen values
        text = d.metrics()
        self.assertTrue(wait_for(lambda: metric(d.metrics(), "vibfuse_mqtt_queued_messages") == 0, 10))
        time.sleep(0.5)
        msgs = sub.snapshot()
        seqs = by_topic(msgs)
        base = "vibfuse/testmine/gw1/"
        self.assert_no_gap_in_order(seqs)
        # Indicators: the latest message of each channel carries exactly the /metrics values.
        for ch in ("alpha", "beta"):
            last = [decode(t, p)[0] for t, p in msgs if t == base + ch + "/indicators"][-1]
            self.assertEqual(last["channel"], ch)
            self.assertEqual(last["labels"]["machine"], "rig")
            n = 0
            # /metrics has one family per indicator in base units (docs/metrics.md, "Indicator
            # families"); the uplink keeps the indicator names and their units.
            for family, (indicator, per_base) in INDICATOR_FAMILIES.items():
                for labels, v in samples(text, family):
                    if labels.get("channel") != ch:
                        continue
                    got = last["indicators"][indicator]["value"]
                    if v != v:  # NaN in /metrics: null in JSON
                        self.assertIsNone(got)
                    else:
                        want = v * per_base
                        self.assertAlmostEqual(got, want, delta=1e-9 * max(1.0, abs(want)))
                    n += 1
            self.assertGreater(n, 3)
            self.assertEqual(last["indicators"]["acceleration_rms_m_s2"]["unit"], "m/s^2")
        # Alarms: one message per transition counted in /metrics.
        for ch in ("alpha", "beta"):
            alarms = [decode(t, p)[0] for t, p in msgs if t == base + ch + "/alarm"]
            want = sum(v for labels, v in samples(text, "vibfuse_alarm_transitions_total")
                       if labels.get("channel") == ch)
            self.assertEqual(len({a["seq"] for a in alarms}), want, alarms)
            self.assertIn(("acceleration_rms_m_s2", "normal", "alert"),
                          [(a["alarm"], a["from"], a["to"]) for a in alarms])
        # Captures: the chunks reassemble to the recorder's file, sample for sample.
        events = os.path.join(self.tmp, "rec", "events")
        # The WAVs (each has a JSON sidecar beside it, docs/recorder.md, not sent as a capture).
        files = sorted(f for f in os.listdir(events) if f.endswith(".wav"))
        self.assertTrue(files)
        chunks = {}
        for t, p in msgs:
            if t.endswith("/capture"):
                h, x = decode(t, p)
                chunks.setdefault(h["file"], {})[h["chunk"]] = (h, x)
        self.assertEqual(sorted(chunks), files)
        for name in files:
            with open(os.path.join(events, name), "rb") as f:
                raw = f.read()
            data = raw[58:]  # docs/recorder.md: 58-byte header, then float32 samples
            want = list(struct.unpack("<%df" % (len(data) // 4), data))
            parts = chunks[name]
            h0 = parts[0][0]
            self.assertEqual(sorted(parts), list(range(h0["chunks"])))
            self.assertGreater(h0["chunks"], 1)  # 4096-byte messages: chunked
            got = [v for k in sorted(parts) for v in parts[k][1]]
            self.assertEqual(got, want)
            self.assertEqual(h0["total_samples"], len(want))
            self.assertEqual(h0["rate_hz"], 1000)
            self.assertIn(str(h0["trigger"]["index"]), name)
            self.assertEqual(h0["trigger"]["index"] - h0["first_index"], 1000)  # 1 s pre-trigger
        # Status: retained "online".
        status = [json.loads(p) for t, p in msgs if t == base + "status"]
        self.assertEqual(status[-1]["state"], "online")
        self.assertGreater(metric(text, "vibfuse_mqtt_acknowledged_messages_total"), 10)
        self.assertEqual(metric(text, "vibfuse_mqtt_connected"), 1)

    def test_broker_outage_no_gap_in_order(self):
        broker, sub, d = self.running(acked=20, period=0.1)
        # The outage is 6 s rather than the 30 s: with reconnect_max_s 2 the daemon
        # goes through the same states (failed attempts at the backoff ceiling, spool growing).
        broker.stop()
        self.assertTrue(wait_for(lambda: d.value("vibfuse_mqtt_connected") == 0, 10))
        time.sleep(6)
        t = d.metrics()
        acked_during = metric(t, "vibfuse_mqtt_acknowledged_messages_total")
        self.assertGreater(metric(t, "vibfuse_mqtt_queued_messages"), 50)
        self.assertGreater(metric(t, "vibfuse_mqtt_queued_bytes"), 10000)
        self.assertGreaterEqual(metric(t, "vibfuse_mqtt_connect_failures_total"), 2)
        self.assertEqual(metric(t, "vibfuse_mqtt_disconnects_total"), 1)
        broker.start()
        self.assertTrue(wait_for(lambda: d.value("vibfuse_mqtt_connected") == 1, 15), d.logs())
        self.assertTrue(wait_for(lambda: d.value("vibfuse_mqtt_queued_messages") == 0, 20), d.logs())
        t = d.metrics()
        self.assertEqual(metric(t, "vibfuse_mqtt_reconnects_total"), 1)
        # The backlog was sent and acknowledged after the reconnect.
        self.assertGreater(metric(t, "vibfuse_mqtt_acknowledged_messages_total"), acked_during + 50)
        self.assertGreaterEqual(metric(t, "vibfuse_mqtt_sent_messages_total"),
                                metric(t, "vibfuse_mqtt_acknowledged_messages_total"))
        self.assertEqual(metric(t, "vibfuse_mqtt_queued_bytes"), 0)
        self.assertEqual(sum(v for _, v in samples(t, "vibfuse_mqtt_dropped_messages_total")), 0)
        sent = metric(t, "vibfuse_mqtt_messages_total", {"kind": "indicators"})
        time.sleep(1.0)
        seqs = by_topic(sub.snapshot())
        self.assert_no_gap_in_order(seqs)
        got = sum(len(set(v)) for k, v in seqs.items() if k.endswith("/indicators"))
        self.assertGreaterEqual(got, sent)  # every spooled indicator message arrived

    def test_kill_9_while_broker_down_then_all_delivered(self):
        broker, sub, d = self.running(acked=10, period=0.1)
        broker.stop()
        self.assertTrue(wait_for(lambda: (d.value("vibfuse_mqtt_queued_messages") or 0) > 40, 15))
        spooled = metric(d.metrics(), "vibfuse_mqtt_messages_total", {"kind": "indicators"})
        d.kill9()
        broker.start()
        d2 = self.keep(Daemon(self.tmp, mqtt_port=broker.port, period=0.1))
        self.assertTrue(wait_for(lambda: "from the previous run" in d2.logs(), 10), d2.logs())
        self.assertTrue(wait_for(lambda: d2.value("vibfuse_mqtt_connected") == 1, 15), d2.logs())
        self.assertTrue(wait_for(lambda: d2.value("vibfuse_mqtt_queued_messages") == 0, 20), d2.logs())
        time.sleep(1.0)
        seqs = by_topic(sub.snapshot())
        self.assert_no_gap_in_order(seqs)  # numbering continued after the restart
        got = {k: max(v) for k, v in seqs.items() if k.endswith("/indicators")}
        # Everything the first daemon had spooled (and then more from the second) arrived.
        self.assertGreater(sum(got.values()), spooled)

    def test_spool_limit_drops_oldest_keeps_newest(self):
        broker, sub, d = self.running(acked=10, period=0.1, spool_bytes=65536)
        broker.stop()
        full = lambda: (d.value("vibfuse_mqtt_dropped_messages_total", {"reason": "spool_full"}) or 0) > 20
        self.assertTrue(wait_for(full, 40), d.logs())
        t = d.metrics()
        self.assertLessEqual(metric(t, "vibfuse_mqtt_queued_bytes"), 65536)
        broker.start()
        self.assertTrue(wait_for(lambda: d.value("vibfuse_mqtt_queued_messages") == 0, 20), d.logs())
        t = d.metrics()
        dropped = metric(t, "vibfuse_mqtt_dropped_messages_total", {"reason": "spool_full"})
        spooled = sum(v for _, v in samples(t, "vibfuse_mqtt_messages_total"))
        time.sleep(1.0)
        seqs = by_topic(sub.snapshot())
        missing = 0
        for topic, s in seqs.items():
            seen = set(s)
            missing += max(seen) - len(seen)
            # The newest are there: the last 20 numbers of every indicator topic arrived.
            if topic.endswith("/indicators"):
                top = max(seen)
                self.assertTrue(set(range(top - 19, top + 1)) <= seen, topic)
        self.assertGreater(missing, 0)
        # A message the broker took just before it stopped, whose PUBACK was lost, may arrive
        # and still be counted dropped: at most inflight_messages (64) of those.
        self.assertLessEqual(missing, dropped)
        self.assertGreaterEqual(missing, dropped - 64)
        self.assertGreater(spooled, dropped)

    def make_ca(self):
        """A CA and a server certificate for localhost / 127.0.0.1, made with the openssl CLI."""
        o = lambda *a: subprocess.run(["openssl", *a], cwd=self.tmp, check=True,
                                      capture_output=True, timeout=60)
        o("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.crt",
          "-days", "2", "-subj", "/CN=vibfuse test CA")
        o("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "server.key", "-out", "server.csr",
          "-subj", "/CN=localhost")
        with open(os.path.join(self.tmp, "san.ext"), "w") as f:
            f.write("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
        o("x509", "-req", "-in", "server.csr", "-CA", "ca.crt", "-CAkey", "ca.key",
          "-CAcreateserial", "-out", "server.crt", "-days", "2", "-extfile", "san.ext")
        return [os.path.join(self.tmp, n) for n in ("ca.crt", "server.crt", "server.key")]

    def test_tls_with_test_ca(self):
        ca, crt, key = self.make_ca()
        broker = self.keep(Broker(self.tmp, listener_extra="cafile %s\ncertfile %s\nkeyfile %s\n"
                                  % (ca, crt, key)))
        sub = self.keep(Subscriber(broker.port, tls_ca=ca))
        d = self.keep(Daemon(self.tmp, host="localhost", mqtt_port=broker.port,
                             extra="        tls: {ca_file: \"%s\"}\n" % ca))
        self.assertTrue(wait_for(lambda: (d.value("vibfuse_mqtt_acknowledged_messages_total") or 0) > 5, 20),
                        d.logs())
        self.assertIn("TLS", d.logs())
        self.assertTrue(wait_for(lambda: any(t.endswith("/indicators") for t, _ in sub.snapshot()), 10))
        # A CA that did not sign the broker's certificate: no session, a clear line, no crash.
        other = os.path.join(self.tmp, "other")
        os.makedirs(other)
        subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout",
                        "o.key", "-out", "o.crt", "-days", "2", "-subj", "/CN=other"], cwd=other,
                       check=True, capture_output=True, timeout=60)
        d.close()
        d2 = self.keep(Daemon(self.tmp, host="localhost", mqtt_port=broker.port,
                              extra="        tls: {ca_file: \"%s\"}\n" % os.path.join(other, "o.crt")))
        self.assertTrue(wait_for(lambda: (d2.value("vibfuse_mqtt_connect_failures_total") or 0) >= 2, 20),
                        d2.logs())
        self.assertEqual(d2.value("vibfuse_mqtt_connected"), 0)
        self.assertIn("cannot connect to localhost:%d" % broker.port, d2.logs())

    def test_wrong_password_and_unknown_host_back_off(self):
        pw = os.path.join(self.tmp, "broker.passwd")
        subprocess.run(["mosquitto_passwd", "-c", "-b", pw, "gw1", "right"], check=True,
                       capture_output=True, timeout=30)
        broker = self.keep(Broker(self.tmp, extra="allow_anonymous false\npassword_file %s\n" % pw))
        wrong = os.path.join(self.tmp, "wrong.pw")
        with open(wrong, "w") as f:
            f.write("wrong\n")
        d = self.keep(Daemon(self.tmp, mqtt_port=broker.port,
                             extra="        username: gw1\n        password_file: \"%s\"\n" % wrong))
        fused = lambda: d.value("vibfuse_channel_samples_fused_total", {"channel": "alpha"}) or 0
        self.assertTrue(wait_for(lambda: fused() > 0, 10), d.logs())
        time.sleep(6)
        t = d.metrics()
        fails = metric(t, "vibfuse_mqtt_connect_failures_total")
        # Backoff 0.5, 1, 2, 2, ... s: in ~6 s a handful of attempts, not a tight loop.
        self.assertGreaterEqual(fails, 3, d.logs())
        self.assertLessEqual(fails, 8, d.logs())
        self.assertEqual(metric(t, "vibfuse_mqtt_connected"), 0)
        self.assertRegex(d.logs(), r"mqtt: cannot connect to 127\.0\.0\.1:\d+: broker refused the "
                                   r"connection: Not authori[sz]ed")
        # The rest of the daemon is unaffected: fusion and indicators run on, spooling goes on.
        before = fused()
        time.sleep(1.0)
        self.assertGreater(fused() - before, 500)
        self.assertGreater(d.value("vibfuse_mqtt_queued_messages"), 5)
        self.assertIsNone(d.proc.poll())
        d.close()
        d2 = self.keep(Daemon(self.tmp, host="no-such-broker.invalid", mqtt_port=1883))
        self.assertTrue(wait_for(lambda: (d2.value("vibfuse_mqtt_connect_failures_total") or 0) >= 2, 30),
                        d2.logs())
        self.assertIn("mqtt: cannot connect to no-such-broker.invalid:1883", d2.logs())
        self.assertIsNone(d2.proc.poll())
        b = d2.value("vibfuse_channel_samples_fused_total", {"channel": "alpha"})
        time.sleep(1.0)
        self.assertGreater(d2.value("vibfuse_channel_samples_fused_total", {"channel": "alpha"}) - b, 500)


if __name__ == "__main__":
    VIBFUSED = sys.argv.pop(1)
    unittest.main()
