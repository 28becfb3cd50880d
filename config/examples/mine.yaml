# A mine gateway: one slow mill measured at the drive end in three axes. Piezo at 25.6 kHz,
# quartz at 200 Hz (r = 128), exponential thermal drift (docs/scenarios.md, scenario `mine`).
# Production fusion settings: the joint method with a 20 ms lag, the whole band kept.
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
      # Joint fusion with a 20 ms lag: below the quartz corner the fused noise is the optimal
      # combination of both sensors' (docs/fusion.md, "Joint fusion"). The quartz rolls off at
      # 50 Hz (2nd order); the model of that response makes the quartz-piezo difference cancel
      # the vibration exactly. Noise: sigma1 = 3 mm/s^2, sigma2 = 30 mm/s^2.
      method: joint
      lag_s: 0.02
      drift: {quartz_corner_hz: 50, quartz_order: 2, observation_var: 9.09e-4}
      denoise: {measurement_var: 9.0e-4}
  - name: mill1-de-y
    high: de-y-piezo
    low: de-y-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: y}
    fusion:
      lag_s: 0.02
      drift: {quartz_corner_hz: 50, observation_var: 9.09e-4}
      denoise: {measurement_var: 9.0e-4}
  - name: mill1-de-z
    high: de-z-piezo
    low: de-z-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: z}
    fusion:
      lag_s: 0.02
      drift: {quartz_corner_hz: 50, observation_var: 9.09e-4}
      denoise: {measurement_var: 9.0e-4}
outputs:
  metrics: {window_s: 1.0}
logging: {level: info, journal: auto}

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
