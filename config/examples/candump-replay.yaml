# Replays a field recording made with `candump -l can0` through the same frame layouts as
# config/examples/can.yaml (docs/can.md). speed: 1 keeps the logged timing, 10 replays ten times
# faster, 0 as fast as possible; loop: true starts again at the end (indices keep increasing and
# the wrap is marked as a gap). Malformed or truncated lines are counted and skipped.
sources:
  - name: mill1-replay
    type: candump
    settings:
      file: /var/lib/vibfuse/recordings/mill1-can0.log
      speed: 1
      loop: true
      interface: can0                   # only lines logged on can0
      layouts:
        - {id: 0x18FF1001, extended: true, fd: true, stream: de-x-piezo, samples_per_frame: 30,
           type: int16, scale: 0.000305185, sequence_byte: 60}
        - {id: 0x201, stream: de-x-quartz, type: float32, index_byte: 4}
streams:
  - name: de-x-piezo
    unit: g
    rate_hz: 25600
    queue_blocks: 128
    calibration: {sensitivity: 0.05}
  - name: de-x-quartz
    unit: g
    rate_hz: 200
channels:
  - name: mill1-de-x
    high: de-x-piezo
    low: de-x-quartz
    ratio: 128
    labels: {site: north-pit, machine: mill1, point: drive-end, axis: x}
    fusion:
      drift: {method: local_poly, order_q: 2}
outputs:

http: {listen: 127.0.0.1:9787}   # /metrics, API, live view and web UI (docs/http.md)
