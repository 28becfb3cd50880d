# A mine gateway: one slow mill measured at the drive end in three axes. Piezo at 25.6 kHz,
# quartz at 200 Hz (r = 128), exponential thermal drift (docs/scenarios.md, scenario `mine`).
# Production fusion settings: local polynomial stage 1, steady-state stage 2.
# On real hardware replace the simulated source by a modbus or can source (docs/config.md).
sources:
  - name: mill1-sim
    type: simulated
    settings:
      speed: realtime
      channels:
        - {piezo_stream: de-x-piezo, quartz_stream: de-x-quartz, scenario: {name: mine, seed: 11}}
        - {piezo_stream: de-y-piezo, quartz_stream: de-y-quartz, scenario: {name: mine, seed: 12}}
        - {piezo_stream: de-z-piezo, quartz_stream: de-z-quartz, scenario: {name: mine, seed: 13}}
streams:
  - {name: de-x-piezo,  unit: m/s2, rate_hz: 25600, queue_blocks: 128}
  - {name: de-x-quartz, unit: m/s2, rate_hz: 200}
  - {name: de-y-piezo,  unit: m/s2, rate_hz: 25600, queue_blocks: 128}
  - {name: de-y-quartz, unit: m/s2, rate_hz: 200}
  - {name: de-z-piezo,  unit: m/s2, rate_hz: 25600, queue_blocks: 128}
  - {name: de-z-quartz, unit: m/s2, rate_hz: 200}
channels:
  - name: mill1-de-x
    high: de-x-piezo
    low: de-x-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: x}
    max_low_delay_s: 0.5     # Modbus quartz readings may come in late batches
    fusion:
      # The quartz rolls off at 50 Hz (2nd order); modelling that on the piezo keeps the shaft
      # lines out of the drift estimate (docs/fusion.md, "Stage-1 observation").
      drift: {method: local_poly, order_q: 2, process_noise_per_s: 1.0e-6, anchor_period_s: 10,
              quartz_corner_hz: 50, quartz_order: 2}
      denoise: {method: steady_state, order_p: 2, signal_bandwidth_hz: 5000}
  - name: mill1-de-y
    high: de-y-piezo
    low: de-y-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: y}
    fusion:
      drift: {method: local_poly, order_q: 2, quartz_corner_hz: 50}
  - name: mill1-de-z
    high: de-z-piezo
    low: de-z-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: z}
    fusion:
      drift: {method: local_poly, order_q: 2, quartz_corner_hz: 50}
outputs:
  metrics: {window_s: 1.0}
logging: {level: info, journal: auto}

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
