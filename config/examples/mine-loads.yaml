# A mill whose load (and VFD speed) alternates between full and half: operating states from the
# measured pinion speed, velocity alarm levels learnt per state by ISO 20816-1's rule, and
# captures on an interval, on each state change and on a 25 % change of velocity, each with a
# JSON sidecar (docs/alarms.md "Operating states", "Learned baselines"; docs/recorder.md).
# Simulated with the `mine-loads` scenario (docs/scenarios.md); learning is shortened to 5 min
# per state so the demo gets levels quickly (production: 14 days, the default).
sources:
  - name: mill1-sim
    type: simulated
    settings:
      speed: realtime
      channels:
        - {piezo_stream: de-x-piezo, quartz_stream: de-x-quartz,
           scenario: {name: mine-loads, seed: 11}}
streams:
  - {name: de-x-piezo,  unit: m/s2, rate_hz: 25600, queue_blocks: 128}
  - {name: de-x-quartz, unit: m/s2, rate_hz: 200}
channels:
  - name: mill1-de-x
    high: de-x-piezo
    low: de-x-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: x}
    fusion:
      lag_s: 0.02
      drift: {quartz_corner_hz: 50, observation_var: 9.09e-4}
      denoise: {measurement_var: 9.0e-4}
outputs:
  metrics: {window_s: 1.0}
  publishers:
    - name: monitor
      type: monitoring
      settings:
        # The pinion runs at 24.6 Hz (full) or 16.4 Hz (half): search 15.4 .. 25.6 Hz.
        indicators: {shaft_speed_hz: 20.5, speed_search: {tolerance: 0.25}}
        alarms:
          states:
            min_dwell_s: 3
            settle_s: 2
            list:
              - {name: half_load, min_speed_hz: 12, max_speed_hz: 20}
              - {name: full_load, min_speed_hz: 20, max_speed_hz: 30}
          rules:
            # ISO 20816-1: alert = baseline + 0.25 x B/C (at most 1.25 x B/C), danger = C/D;
            # group 2 rigid zones (B/C 2.8, C/D 4.5 mm/s).
            - {indicator: velocity_rms_mm_s, learned: {iso_group: 2, iso_foundation: rigid},
               on_delay_s: 5, off_delay_s: 10}
          baselines:
            learn_s: 300
            file: /var/lib/vibfuse/baselines.json
            save_period_s: 60
            relearn_id: "2026-12"   # change and reload (SIGHUP) to relearn every baseline
        captures: {interval_s: 14400, on_state_change: true, indicator_change_pct: 25,
                   indicators: [velocity_rms_mm_s, kurtosis]}
    - name: recorder
      type: recorder
      settings: {dir: /var/lib/vibfuse/recordings, continuous: false, event_pre_s: 2,
                 event_post_s: 3}
logging: {level: info, journal: auto}

# Relearning and on-request captures are writes: they need the bearer token (docs/http.md).
http: {listen: 127.0.0.1:9787, auth: {token_file: ""}}
