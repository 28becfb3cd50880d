# A Modbus TCP vibration DAQ (one device = one source = one thread). The piezo channel is
# buffered in the device: a uint32 sample counter at 1000 and the latest 120 int16 samples right
# after it (block mode: 122 registers, so counter and window come from one reply); lost and
# repeated samples become gaps in the stream's indices. The quartz accelerometer is a plain
# float32 input register polled at its own rate: one sample per poll period. Settings reference
# and the word/byte-order table: docs/modbus.md.
sources:
  - name: mill1-daq
    type: modbus
    settings:
      transport: tcp
      host: 192.168.10.20
      port: 502
      unit_id: 1
      response_timeout_s: 0.3
      pause_after_connect_s: 0.2        # this DAQ drops requests sent right after accept
      max_registers_per_request: 125
      reconnect_initial_s: 0.2
      reconnect_max_s: 10
      streams:
        - name: de-x-piezo
          function: holding
          address: 1002                 # window: 120 x int16, oldest first
          type: int16
          order: ABCD
          scale: 0.000305185            # 10 V / 32767 counts: raw volts, calibrated below
          poll_period_s: 0.03           # window holds 0.12 s at 1000 Hz: 4x margin
          block: {counter_address: 1000, counter_type: uint32, samples: 120}
        - name: de-x-quartz
          function: input
          address: 30
          type: float32
          order: CDAB                   # many PLCs and DAQs swap words
          poll_period_s: 0.01           # = 1 / rate_hz of the stream
          valid_min: -20                # g; beyond the sensor's range means a wiring fault
          valid_max: 20
streams:
  - name: de-x-piezo
    unit: g
    rate_hz: 1000
    calibration: {sensitivity: 0.1}     # V/g
  - name: de-x-quartz
    unit: g
    rate_hz: 100
channels:
  - name: mill1-de-x
    high: de-x-piezo
    low: de-x-quartz
    ratio: 10
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: x}
    max_low_delay_s: 0.5
    fusion:
      drift: {method: local_poly, order_q: 2}
      denoise: {signal_bandwidth_hz: 200}   # must stay below fs2/2 = 500 Hz
outputs:

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
