# A CAN FD vibration DAQ on can0 (docs/can.md). The piezo channel sends 64-byte FD frames of 30
# int16 samples with a frame counter in byte 60, so lost frames become gaps in the stream; the
# quartz accelerometer sends classic frames holding one float32 sample in g and a 32-bit sample
# index. Bring the interface up first, e.g.:
#   ip link set can0 type can bitrate 1000000 dbitrate 5000000 fd on restart-ms 100
#   ip link set can0 up
# At 25.6 kHz a piezo stream needs CAN FD: classic CAN (1 Mbit/s) carries less than one (docs/can.md).
sources:
  - name: mill1-can
    type: socketcan
    settings:
      interface: can0
      layouts:
        - id: 0x18FF1001
          extended: true
          fd: true
          stream: de-x-piezo
          samples_per_frame: 30
          type: int16
          endian: little
          scale: 0.000305185            # 10 V / 32767 counts: raw volts, calibrated below
          sequence_byte: 60             # frame length 64 (61 bytes used, next FD length)
        - id: 0x201
          stream: de-x-quartz
          type: float32
          samples_per_frame: 1
          index_byte: 4                 # uint32 sample index in bytes 4..7
      error_frames: true
      reopen_on_bus_off: true
      reconnect_min_s: 0.1
      reconnect_max_s: 5
      rate_check_period_s: 1
      behind_tolerance: 0.05
      receive_buffer_bytes: 1048576     # 20 ms bursts of 30-sample frames need headroom
streams:
  - name: de-x-piezo
    unit: g
    rate_hz: 25600
    queue_blocks: 128
    calibration: {sensitivity: 0.05}    # V/g (piezo + charge amplifier)
  - name: de-x-quartz
    unit: g
    rate_hz: 200
channels:
  - name: mill1-de-x
    high: de-x-piezo
    low: de-x-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: x}
    max_low_delay_s: 0.5
    fusion:
      drift: {method: local_poly, order_q: 2}
outputs:

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
