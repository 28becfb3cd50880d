# A Modbus RTU (RS-485) quartz accelerometer transmitter and a buffering piezo DAQ on the same
# line would share one bus; here each is on its own port, since one source owns one serial device
# (docs/modbus.md, "Wiring"). The quartz transmitter exposes its latest 20 float32 samples with a
# uint16 counter after them (block mode, one 41-register request); the piezo DAQ on a second
# adapter buffers 250 int16 samples.
sources:
  - name: conveyor-quartz
    type: modbus
    settings:
      transport: rtu
      device: /dev/ttyUSB0
      baud: 38400
      parity: E                         # Modbus RTU default: 8E1
      data_bits: 8
      stop_bits: 1
      unit_id: 7
      response_timeout_s: 0.2
      pause_between_requests_s: 0.004   # RS-485 turnaround of the transmitter
      streams:
        - name: tail-z-quartz
          address: 100                  # 20 x float32 ABCD, then the counter at 140
          type: float32
          order: ABCD
          poll_period_s: 0.1            # window holds 0.2 s at 100 Hz
          block: {counter_address: 140, counter_type: uint16, samples: 20}
  - name: conveyor-piezo
    type: modbus
    settings:
      transport: rtu
      device: /dev/ttyUSB1
      baud: 115200
      parity: N
      stop_bits: 2                      # 8N2 keeps 11 bits per character without parity
      unit_id: 1
      max_registers_per_request: 64     # this DAQ rejects longer reads (exception 3)
      streams:
        - name: tail-z-piezo
          address: 2
          type: int16
          scale: 0.0001                 # g per count
          poll_period_s: 0.05
          block: {counter_address: 0, counter_type: uint32, samples: 250}
streams:
  - name: tail-z-piezo
    unit: g
    rate_hz: 1000
  - name: tail-z-quartz
    unit: g
    rate_hz: 100
channels:
  - name: conveyor-tail-z
    high: tail-z-piezo
    low: tail-z-quartz
    ratio: 10
    labels: {site: north-pit, machine: conveyor2, point: tail-pulley, axis: z}
    max_low_delay_s: 0.5
    fusion:
      drift: {method: local_poly, order_q: 2}
      denoise: {signal_bandwidth_hz: 200}   # must stay below fs2/2 = 500 Hz
outputs:

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
