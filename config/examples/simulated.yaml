# vibfused example: two measurement points of a slow mill, simulated. This is what `make run` uses:
#   build/bin/vibfused --config config/examples/simulated.yaml
# then browse http://127.0.0.1:9787/ (web UI; /metrics for Prometheus). Check a file without running it:
#   build/bin/vibfused --check-config config/examples/simulated.yaml
# Every key is documented in docs/config.md; units are in the key names (rate_hz, _s).

# Acquisition sources. Each one is a plugin (`type`) whose `settings` the plugin validates; the
# streams a source produces must be declared under `streams:` below, each fed by exactly one
# source.
sources:
  - name: sim
    type: simulated
    settings:
      mode: scenario          # generate live from the scenario generator
      speed: realtime         # paced by CLOCK_MONOTONIC, like real hardware
      channels:
        - piezo_stream: mill-de-piezo
          quartz_stream: mill-de-quartz
          scenario: {name: mine, seed: 1}
        - piezo_stream: mill-nde-piezo
          quartz_stream: mill-nde-quartz
          scenario: {name: mine, seed: 2}
    backoff: {initial_s: 0.5, max_s: 30}   # restart delay after a plugin failure

# Sampled streams: unit of the calibrated value (g or m/s2; the daemon works in m/s^2), nominal
# rate, and the calibration from raw sensor output (value = sign * (raw - offset) / sensitivity).
streams:
  - {name: mill-de-piezo,   unit: m/s2, rate_hz: 25600}
  - {name: mill-de-quartz,  unit: m/s2, rate_hz: 200}
  - {name: mill-nde-piezo,  unit: m/s2, rate_hz: 25600}
  - {name: mill-nde-quartz, unit: m/s2, rate_hz: 200}

# Fused channels: a drifting high-rate piezo stream and a drift-free low-rate quartz stream of the
# same point, sharing one sample clock. `ratio` must be exactly rate_hz(high) / rate_hz(low).
channels:
  - name: mill-de
    high: mill-de-piezo
    low: mill-de-quartz
    ratio: 128
    labels: {machine: mill1, point: drive-end, axis: radial}   # added to every channel metric
    degraded_after_periods: 10   # no quartz sample for 10 periods (50 ms) -> degraded
    fusion:
      drift:   {method: local_poly, order_q: 2, process_noise_per_s: 1.0e-6, observation_var: 1.0e-3}
      denoise: {method: steady_state, order_p: 2, signal_bandwidth_hz: 5000, signal_rms: 1.0,
                measurement_var: 9.0e-4}
  - name: mill-nde
    high: mill-nde-piezo
    low: mill-nde-quartz
    ratio: 128
    labels: {machine: mill1, point: non-drive-end, axis: radial}
    fusion:
      drift:   {method: local_poly, order_q: 2, process_noise_per_s: 1.0e-6, observation_var: 1.0e-3}
      denoise: {method: steady_state, order_p: 2, signal_bandwidth_hz: 5000, signal_rms: 1.0,
                measurement_var: 9.0e-4}

outputs:
  metrics:
    window_s: 1.0            # window of the fused RMS / peak gauges
  publishers:                # each runs on its own thread behind its own ring (docs/threads.md)
    - name: monitor
      type: monitoring         # indicators + ISO 10816-3 velocity alarms (docs/indicators.md, alarms.md)
      settings: {}
    - name: waveforms
      type: stream             # fused waveforms on TCP 127.0.0.1:7878 (vibfuse-tap), and the
      settings: {}             # waveform/spectrum API and live view on the HTTP server below
    # Fleet uplink (docs/mqtt.md): indicators, alarm transitions and event captures to an MQTT
    # broker, spooled on disk while the link is down. Off here so `make run` needs no broker;
    # uncomment with a broker on 127.0.0.1:1883 (e.g. `docker compose -f docker/compose.yaml up
    # mosquitto`, or Debian's mosquitto) and subscribe with `mosquitto_sub -t 'vibfuse/#' -v`.
    # - name: uplink
    #   type: mqtt
    #   settings:
    #     host: 127.0.0.1
    #     port: 1883
    #     site: demo-mine
    #     gateway: gw1
    #     period_s: 1
    #     spool_dir: /tmp/vibfuse-mqtt-spool   # default /var/lib/vibfuse/mqtt (StateDirectory)
    #     spool_max_bytes: 268435456
    #     fsync: interval

# The one HTTP server: the web UI at /, /metrics, the JSON API and the live WebSocket
# (docs/http.md). Loopback only; a free exporter port (docs/metrics.md).
http:
  listen: 127.0.0.1:9787
  auth: {token_file: ""}     # a file with a bearer token enables alarm acknowledgement

logging:
  level: info
  journal: auto              # journal when started by systemd, else stderr
