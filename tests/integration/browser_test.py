#!/usr/bin/env python3
"""The web UI in a real browser: headless Chromium (Debian chromium + chromium-driver, driven by
python3-selenium) loads / from a running vibfused on a simulated 40 Hz sine, waits for the plots,
and checks what the page itself plotted: the live waveform's peak is the sine's amplitude within
2 %, the spectrum's highest line is at the sine's frequency. It then acknowledges the latched alarm
from the alarms page: refused with a wrong token (nothing acknowledged in /metrics), accepted with
the right one (counted in /metrics), and the token is asked for once; the alarm's event capture
is listed on the captures page and its link downloads a WAV file. A screenshot of the channel
page is saved as an artifact (argv[2], default ./browser-channel.png). With argv[3] == "tls" the
daemon serves HTTPS/WSS on a self-signed certificate made here with the openssl CLI (the browser
is told to accept it), so the same checks run through the TLS relay."""

import json
import os
import re
import shutil
import signal
import ssl
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.request

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

AMPLITUDE = 9.80665  # paper-sec5: a 40 Hz sine of 1 g amplitude, in m/s^2
FREQ_HZ = 40.0
TOKEN = "browser-test-token-7f3a"

CONFIG = """
sources:
  - name: rig
    type: simulated
    settings:
      speed: realtime
      channels:
        - piezo_stream: piezo
          quartz_stream: quartz
          scenario: {{name: paper-sec5, seed: 1, noise1_std: 0, noise2_std: 0, drift_scale: 0}}
streams:
  - {{name: piezo, unit: g, rate_hz: 1000}}
  - {{name: quartz, unit: g, rate_hz: 100}}
channels:
  - name: shaker
    high: piezo
    low: quartz
    ratio: 10
    labels: {{machine: test-rig, point: shaker, axis: z}}
    fusion: {{denoise: {{signal_bandwidth_hz: 200}}}}
outputs:
  publishers:
    - name: monitor
      type: monitoring
      settings:
        indicators: {{velocity_high_hz: 400}}
        alarms:
          rules:
            - {{indicator: acceleration_rms_m_s2, alert: 1.0, latch: true, on_delay_s: 0}}
    - {{name: waveforms, type: stream, settings: {{listen: "127.0.0.1:0"}}}}
    - name: rec
      type: recorder
      settings: {{dir: {rec_dir}, continuous: false, event_pre_s: 0.5, event_post_s: 0.5}}
http:
  listen: 127.0.0.1:0
  auth: {{token_file: {token_file}}}
{tls}
logging: {{level: info, journal: "off"}}
"""


def acks(metrics_text):
    m = re.search(r'^vibfuse_alarm_acknowledgements_total\{[^}]*channel="shaker"[^}]*\} (\S+)$',
                  metrics_text, re.M)
    return float(m.group(1)) if m else -1.0


class BrowserTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="vibfuse-browser-")
        token_file = os.path.join(self.tmp, "token")
        with open(token_file, "w") as f:
            f.write(TOKEN + "\n")
        cfg = os.path.join(self.tmp, "sine.yaml")
        with open(cfg, "w") as f:
            tls = ""
            if TLS:
                cert, key = os.path.join(self.tmp, "cert.pem"), os.path.join(self.tmp, "key.pem")
                subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes",
                                "-days", "1", "-subj", "/CN=127.0.0.1",
                                "-addext", "subjectAltName=IP:127.0.0.1", "-keyout", key,
                                "-out", cert], check=True, capture_output=True, timeout=60)
                tls = "  tls: {cert_file: %s, key_file: %s}\n" % (cert, key)
            f.write(CONFIG.format(token_file=token_file, tls=tls,
                                  rec_dir=os.path.join(self.tmp, "recordings")))
        self.log = open(os.path.join(self.tmp, "vibfused.log"), "w")
        self.proc = subprocess.Popen([VIBFUSED, "--config", cfg], stdout=self.log,
                                     stderr=subprocess.STDOUT)
        # The daemon binds port 0 and logs the port it got: a port picked free here could be taken
        # by another process before the daemon binds it (seen once, with other test runs beside).
        deadline = time.monotonic() + 15
        self.base = None
        while True:
            try:
                if self.base is None:
                    m = re.search(r"http: serving on \S+ \(port (\d+)\)", self.logs())
                    if m:
                        self.port = int(m.group(1))
                        self.base = "%s://127.0.0.1:%d" % ("https" if TLS else "http", self.port)
                if self.base is not None:
                    self.metrics()
                    break
            except OSError:
                pass
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.fail("vibfused did not serve /metrics; log:\n" + self.logs())
            time.sleep(0.1)
        opts = webdriver.ChromeOptions()
        opts.binary_location = "/usr/bin/chromium"
        for a in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1280,1800",
                  "--user-data-dir=" + os.path.join(self.tmp, "chromium-profile")):
            opts.add_argument(a)
        if TLS:
            opts.add_argument("--ignore-certificate-errors")  # the test's self-signed certificate
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        self.driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
        self.driver.set_page_load_timeout(30)

    def tearDown(self):
        self.driver.quit()
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def logs(self):
        self.log.flush()
        with open(os.path.join(self.tmp, "vibfused.log")) as f:
            return f.read()[-3000:]

    def metrics(self):
        ctx = None
        if TLS:
            ctx = ssl.create_default_context(cafile=os.path.join(self.tmp, "cert.pem"))
        with urllib.request.urlopen(self.base + "/metrics", timeout=5, context=ctx) as r:
            return r.read().decode()

    def js(self, script):
        return self.driver.execute_script(script)

    def wait_js(self, script, timeout=30, what=""):
        WebDriverWait(self.driver, timeout, poll_frequency=0.2).until(
            lambda d: d.execute_script(script), what or script)

    def test_live_plots_and_acknowledge(self):
        d = self.driver
        d.get(self.base + "/")
        self.wait_js("return document.querySelector('#overview tr[data-channel=\"shaker\"]')",
                     what="overview row")
        row = d.find_element(By.CSS_SELECTOR, '#overview tr[data-channel="shaker"]').text
        for label in ("test-rig", "shaker", "z"):
            self.assertIn(label, row)

        d.get(self.base + "/#/channel/shaker")
        # The live view sends 15 frames/s; the spectrum needs 4096 samples (4.1 s at 1 kHz).
        self.wait_js("return window.vibfuse.live && window.vibfuse.live.frames >= 5",
                     what="live frames")
        self.wait_js("return window.vibfuse.spectrum && window.vibfuse.spectrum.n_fft == 4096",
                     timeout=40, what="spectrum")
        # Read back what the plots hold (uPlot's own data arrays), not a side value.
        wave = self.js("const d = window.vibfuse.plots.waveform.data;"
                       "return {max: Math.max(...d[2]), min: Math.min(...d[1]), n: d[0].length};")
        self.assertGreater(wave["n"], 100)
        self.assertLess(abs(wave["max"] - AMPLITUDE) / AMPLITUDE, 0.02, wave)
        self.assertLess(abs(-wave["min"] - AMPLITUDE) / AMPLITUDE, 0.02, wave)
        spec = self.js("const d = window.vibfuse.plots.spectrum.data; let k = 0;"
                       "for (let i = 1; i < d[1].length; i++) if (d[1][i] > d[1][k]) k = i;"
                       "return {hz: d[0][k], amp: d[1][k], df: d[0][1] - d[0][0]};")
        self.assertLessEqual(abs(spec["hz"] - FREQ_HZ), spec["df"], spec)
        self.assertLess(abs(spec["amp"] - AMPLITUDE) / AMPLITUDE, 0.02, spec)
        # The waterfall (rows drawn by the page from the spectra): its loudest column is 40 Hz.
        self.wait_js("return window.vibfuse.waterfall && window.vibfuse.waterfall.rows >= 2",
                     what="waterfall rows")
        fall = self.js("return window.vibfuse.waterfall;")
        self.assertLessEqual(abs(fall["peak_hz"] - FREQ_HZ), fall["column_hz"], fall)
        # A few more rows so the picture shows the waterfall, then the screenshot artifact.
        self.wait_js("return window.vibfuse.waterfall.rows >= 6", what="waterfall rows")
        d.save_screenshot(SCREENSHOT)
        print("screenshot: " + os.path.abspath(SCREENSHOT))

        d.get(self.base + "/#/alarms")
        button = 'button.ack[data-channel="shaker"]'
        self.wait_js("return document.querySelector('%s')" % button.replace("'", "\\'"),
                     what="acknowledge button")
        self.assertEqual(acks(self.metrics()), 0.0)

        def click_ack():
            self.wait_js("return document.querySelector('%s')" % button.replace("'", "\\'"))
            d.find_element(By.CSS_SELECTOR, button).click()

        def give_token(token):
            self.wait_js("return !document.getElementById('token-dialog').hidden",
                         what="token dialog")
            d.find_element(By.ID, "token").send_keys(token)
            d.find_element(By.ID, "token-save").click()

        # Wrong token: refused, nothing acknowledged.
        click_ack()
        give_token("not-the-token")
        self.wait_js("return window.vibfuse.ack && window.vibfuse.ack.status == 401",
                     what="401 answer")
        self.assertIn("refused (401)", d.find_element(By.ID, "ack-status").text)
        time.sleep(0.5)
        self.assertEqual(acks(self.metrics()), 0.0)
        # The right token: accepted and counted by the monitoring publisher.
        click_ack()
        give_token(TOKEN)
        self.wait_js("return window.vibfuse.ack && window.vibfuse.ack.status == 202",
                     what="202 answer")
        deadline = time.monotonic() + 10
        while acks(self.metrics()) != 1.0 and time.monotonic() < deadline:
            time.sleep(0.1)
        self.assertEqual(acks(self.metrics()), 1.0)
        # Asked once: the next acknowledgement goes out without the dialog.
        self.js("window.vibfuse.ack = null;")
        click_ack()
        self.wait_js("return window.vibfuse.ack && window.vibfuse.ack.status == 202")
        self.assertTrue(self.js("return document.getElementById('token-dialog').hidden"))
        deadline = time.monotonic() + 10
        while acks(self.metrics()) != 2.0 and time.monotonic() < deadline:
            time.sleep(0.1)
        self.assertEqual(acks(self.metrics()), 2.0)
        # The alarm's rise started an event capture: listed on the captures page, and its link
        # downloads the WAV file (fetched by the page itself, same origin).
        d.get(self.base + "/#/captures")
        self.wait_js("return document.querySelector('#captures a[download]')", what="capture link")
        riff = d.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            "const a = document.querySelector('#captures a[download]');"
            "fetch(a.href).then(r => r.arrayBuffer().then(b => done({status: r.status, "
            "type: r.headers.get('Content-Type'), "
            "magic: String.fromCharCode(...new Uint8Array(b.slice(0, 4))), bytes: b.byteLength})));")
        self.assertEqual(riff["status"], 200, riff)
        self.assertEqual(riff["type"], "audio/wav")
        self.assertEqual(riff["magic"], "RIFF")
        self.assertGreater(riff["bytes"], 44)
        # The page ran under the server's Content-Security-Policy without a violation.
        csp = [e["message"] for e in d.get_log("browser") if "Content Security Policy" in e["message"]]
        self.assertEqual(csp, [])


if __name__ == "__main__":
    VIBFUSED = os.path.abspath(sys.argv[1])
    SCREENSHOT = sys.argv[2] if len(sys.argv) > 2 else "browser-channel.png"
    TLS = len(sys.argv) > 3 and sys.argv[3] == "tls"
    unittest.main(argv=[sys.argv[0]], verbosity=2)
