# Wu et al. 2019, Sec. 5 experiment: piezo CA-YD-103 (50 mV/g, axis opposite to the quartz) at
# 1 kHz, quartz HJA-02 (100 mV/g) at 100 Hz (r = 10); 40 Hz sine of 2 g peak-to-peak and about
# 2.2 g/s drift. The scenario emits raw volts; the calibration below turns them into g and the
# daemon into m/s^2. Paper settings: q = 4, Q1 = 1e-6, R1 = 0.11 g^2 (here in (m/s^2)^2).
sources:
  - name: rig
    type: simulated
    settings:
      speed: realtime
      channels:
        - piezo_stream: piezo
          quartz_stream: quartz
          scenario: {name: paper-sec5, seed: 1, output: raw}
streams:
  - name: piezo
    unit: g
    rate_hz: 1000
    calibration: {sensitivity: 0.05, sign: -1}   # V/g, mounted on the opposite axis
  - name: quartz
    unit: g
    rate_hz: 100
    calibration: {sensitivity: 0.1}               # 2 mA/g into 50 ohm
channels:
  - name: sec5
    high: piezo
    low: quartz
    ratio: 10
    labels: {machine: test-rig, point: shaker, axis: z}
    fusion:
      drift: {method: faithful, order_q: 4, faithful_q1: 1.0e-6, observation_var: 10.6}
      denoise: {method: faithful_window, order_p: 2, measurement_var: 0.96,
                faithful_process_var: 9.6e-3}
outputs:

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
