# The simulated example (config/examples/simulated.yaml) for the container: the same sources,
# channels and publishers, but metrics and the stream servers listen on all interfaces of the
# container network (compose.yaml publishes them on the host's loopback only).
# tests/integration/docker_files_test.py keeps the two files in step.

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
  publishers:                # the example's set (config/examples/simulated.yaml), on all interfaces
    - name: monitor
      type: monitoring         # indicators + ISO 10816-3 velocity alarms (docs/indicators.md, alarms.md)
      settings: {}
    - name: waveforms
      type: stream             # fused waveforms on TCP 7878 (vibfuse-tap); waveform/spectrum API and
      settings:                # live view on the HTTP server; compose publishes both on loopback
        listen: 0.0.0.0:7878
    # Fleet uplink to compose's `mosquitto` service (docs/mqtt.md); off like in the example.
    # Uncomment, rebuild, and watch with: docker compose exec mosquitto mosquitto_sub -t 'vibfuse/#' -v
    # - name: uplink
    #   type: mqtt
    #   settings: {host: mosquitto, port: 1883, site: demo-mine, gateway: compose,
    #              spool_dir: /var/lib/vibfuse/mqtt}

# The one HTTP server (docs/http.md): web UI, /metrics, API, live view; inside the container.
http:
  listen: 0.0.0.0:9787
  auth: {token_file: ""}

logging:
  level: info
  journal: auto              # journal when started by systemd, else stderr
