# A variable-speed fan with a keyphasor (docs/orders.md): the simulated mine-runup rotor runs up
# from 2 to 25 Hz and coasts down again through its 12.5 Hz resonance; the `orders` publisher
# tracks 1x and 2x and writes each run-up and coast-down as a Bode table with its critical speed.
# Check it: vibfused --check-config config/examples/runup.yaml
sources:
  - name: fan-sim
    type: simulated
    settings:
      speed: realtime
      channels:
        - {piezo_stream: fan-de-piezo, quartz_stream: fan-de-quartz, tacho_stream: fan-keyphasor,
           scenario: {name: mine-runup, seed: 21, ramp_s: 60}}
streams:
  - {name: fan-de-piezo,  unit: m/s2, rate_hz: 25600, queue_blocks: 128}
  - {name: fan-de-quartz, unit: m/s2, rate_hz: 200}
  # The keyphasor: pulse positions on the piezo's sample clock, one pulse per revolution.
  - name: fan-keyphasor
    kind: pulses
    rate_hz: 25600
    tacho: {pulses_per_rev: 1, timeout_s: 2}
channels:
  - name: fan-de
    high: fan-de-piezo
    low: fan-de-quartz
    ratio: 128
    tacho: fan-keyphasor
    labels: {machine: fan1, point: drive-end, axis: x}
    fusion:
      lag_s: 0.02
      drift: {quartz_corner_hz: 50, observation_var: 9.09e-4}
      denoise: {measurement_var: 9.0e-4}
outputs:
  metrics: {window_s: 1.0}
  publishers:
    - name: orders
      type: orders
      settings:
        dir: /var/lib/vibfuse/recordings/transients
        tracking: {samples_per_rev: 64, track_revs: 4, spectrum_revs: 16, orders: [1, 2]}
        transient: {low_hz: 3, high_hz: 24, direction: both}
    # The indicators use the tacho's speed, and speed_search around 12 Hz when the tacho is lost
    # (then the health alarm tacho_lost is up).
    - name: monitoring
      type: monitoring
      settings:
        indicators: {shaft_speed_hz: 12, speed_search: {tolerance: 0.5}}
logging: {level: info, journal: auto}

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
