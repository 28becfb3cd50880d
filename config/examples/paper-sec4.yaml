# Wu et al. 2019, Sec. 4 simulation: fs2 = 10 kHz, fs1 = 200 Hz (r = 50), band-limited random
# signal of RMS 1 (dimensionless, taken as m/s^2), eq. 24 polynomial drift, sigma1 = 0.01,
# sigma2 = 0.1. Fusion as the paper: faithful stage 1 (q = 4, Q1 = 1e-13, R1 = 1.01e-2) and the
# window LP-Kalman stage 2 (p = 2).
sources:
  - name: sim
    type: simulated
    settings:
      speed: realtime
      channels:
        - {piezo_stream: piezo, quartz_stream: quartz, scenario: {name: paper-sec4, seed: 1}}
streams:
  - {name: piezo,  unit: m/s2, rate_hz: 10000}
  - {name: quartz, unit: m/s2, rate_hz: 200}
channels:
  - name: sec4
    high: piezo
    low: quartz
    ratio: 50
    labels: {machine: simulation, point: sec4, axis: z}
    fusion:
      drift: {method: faithful, order_q: 4, faithful_q1: 1.0e-13, observation_var: 1.01e-2}
      denoise: {method: faithful_window, order_p: 2, measurement_var: 1.0e-2,
                faithful_process_var: 1.0e-8}
outputs:

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
