#!/usr/bin/env python3
"""Generates dashboards/vibfuse.json (run: python3 docker/grafana/gen_dashboard.py).

The dashboard is generated so that every panel follows the same conventions (units, datasource,
channel variable) and so the metric names live in one readable list.
"""
import json
import pathlib

DS = {"type": "prometheus", "uid": "vibfuse-prometheus"}
CH = '{channel=~"$channel"}'
panels = []
y = 0


def target(expr, legend, ref):
    return {"datasource": DS, "expr": expr, "legendFormat": legend, "refId": ref}


def row(title):
    global y
    panels.append({"type": "row", "title": title, "collapsed": False,
                   "gridPos": {"x": 0, "y": y, "w": 24, "h": 1}, "id": len(panels) + 1,
                   "panels": []})
    y += 1


def panel(title, kind, targets, x, w, h=8, unit=None, desc="", overrides=None, mappings=None,
          thresholds=None, custom=None, options=None, minv=None, maxv=None, repeat=None):
    defaults = {}
    if unit:
        defaults["unit"] = unit
    if mappings:
        defaults["mappings"] = mappings
    if thresholds:
        defaults["thresholds"] = {"mode": "absolute", "steps": thresholds}
        defaults["color"] = {"mode": "thresholds"}
    if custom:
        defaults["custom"] = custom
    if minv is not None:
        defaults["min"] = minv
    if maxv is not None:
        defaults["max"] = maxv
    p = {"type": kind, "title": title, "description": desc, "datasource": DS,
         "gridPos": {"x": x, "y": y, "w": w, "h": h}, "id": len(panels) + 1,
         "targets": [target(e, l, chr(ord("A") + i)) for i, (e, l) in enumerate(targets)],
         "fieldConfig": {"defaults": defaults, "overrides": overrides or []},
         "options": options or {"legend": {"displayMode": "list", "placement": "bottom"},
                                "tooltip": {"mode": "multi"}}}
    if repeat:
        p["repeat"] = repeat
        p["repeatDirection"] = "h"
        p["maxPerRow"] = 3
    panels.append(p)


STATE3 = [{"type": "value", "options": {
    "0": {"text": "normal", "color": "green", "index": 0},
    "1": {"text": "alert", "color": "orange", "index": 1},
    "2": {"text": "danger", "color": "red", "index": 2}}}]
DEGRADED = [{"type": "value", "options": {
    "0": {"text": "fused", "color": "green", "index": 0},
    "1": {"text": "degraded", "color": "orange", "index": 1}}}]
CONNECTED = [{"type": "value", "options": {
    "0": {"text": "disconnected", "color": "red", "index": 0},
    "1": {"text": "connected", "color": "green", "index": 1}}}]
RUNNING = [{"type": "value", "options": {
    "0": {"text": "stopped", "color": "blue", "index": 0},
    "1": {"text": "running", "color": "green", "index": 1}}}]
dashed = {"matcher": {"id": "byRegexp", "options": ".*(alert|danger) level.*"},
          "properties": [{"id": "custom.lineStyle", "value": {"fill": "dash", "dash": [10, 10]}},
                         {"id": "custom.lineWidth", "value": 2}]}
timeline_opts = {"showValue": "auto", "mergeValues": True, "rowHeight": 0.8,
                 "legend": {"displayMode": "list", "placement": "bottom"}}

# ---- per channel ----
row("Condition of $channel")
panel("Alarm state", "state-timeline", [
    (f'vibfuse_alarm_state{CH}', "{{channel}} {{alarm}}"),
    (f'vibfuse_machine_running{CH}', "{{channel}} machine running"),
    (f'vibfuse_alarms_suppressed{CH}', "{{channel}} vibration alarms suppressed"),
], 0, 24, 7, mappings=STATE3, options=timeline_opts,
      thresholds=[{"color": "green", "value": None}, {"color": "orange", "value": 1},
                  {"color": "red", "value": 2}],
      desc="0 normal, 1 alert, 2 danger (sensor-health alarms are 0/1). Machine running: 1 "
           "running. Suppressed: 1 while a sensor fault holds the vibration alarms.")
y += 7
# One panel per indicator family (base units, one unit per family: docs/metrics.md, "Indicator
# families"), each with its baseline and, dashed, its alarm levels. (title, stem, unit in the
# family name, Grafana unit, factor shown, extra legend): velocity is exported in m/s and shown in
# mm/s, the ISO 10816-3 unit, so its queries scale by 1000 into Grafana's mm/s unit; displacement
# uses Grafana's metre unit, which picks mm or µm by itself.
INDICATORS = [
    ("Velocity RMS (ISO 10816-3)", "vibfuse_velocity_rms", "meters_per_second", "velocitymms", 1000, ""),
    ("Velocity peak", "vibfuse_velocity_peak", "meters_per_second", "velocitymms", 1000, ""),
    ("Acceleration RMS", "vibfuse_acceleration_rms", "meters_per_second_squared", "accMS2", 1, ""),
    ("Acceleration peak-to-peak", "vibfuse_acceleration_peak_to_peak", "meters_per_second_squared", "accMS2", 1, ""),
    ("Displacement peak-to-peak", "vibfuse_displacement_peak_to_peak", "meters", "lengthm", 1, ""),
    ("Kurtosis", "vibfuse_kurtosis", "ratio", "none", 1, ""),
    ("Crest factor", "vibfuse_crest_factor", "ratio", "none", 1, ""),
    ("Envelope RMS (bearings)", "vibfuse_envelope_rms", "meters_per_second_squared", "accMS2", 1, ""),
    ("Band RMS", "vibfuse_band_acceleration_rms", "meters_per_second_squared", "accMS2", 1, " {{band}}"),
]
for i, (title, stem, unit, gunit, k, extra) in enumerate(INDICATORS):
    scale = f" * {k}" if k != 1 else ""
    panel(title, "timeseries", [
        (f'{stem}_{unit}{CH}{scale}', "{{channel}}" + extra),
        (f'{stem}_baseline_{unit}{CH}{scale}', "{{channel}}" + extra + " baseline {{state}}"),
        (f'{stem}_threshold_{unit}{CH}{scale}', "{{channel}}" + extra + " {{level}} level"),
    ], 8 * (i % 3), 8, 8, unit=gunit, overrides=[dashed],
          desc=f"{stem}_{unit}, its baseline and, dashed, its alarm's alert and danger levels "
               "(none without an alarm).")
    if i % 3 == 2:
        y += 8
panel("Fused RMS and peak", "timeseries", [
    (f'vibfuse_channel_fused_rms_meters_per_second_squared{CH}', "{{channel}} RMS"),
    (f'vibfuse_channel_fused_peak_meters_per_second_squared{CH}', "{{channel}} peak"),
], 0, 8, unit="m/s²", desc="Fused acceleration over the last metrics window.")
panel("Drift estimate (piezo)", "timeseries", [
    (f'vibfuse_channel_drift_meters_per_second_squared{CH}', "{{channel}} drift"),
], 8, 8, unit="m/s²", desc="Stage-1 drift of the high-rate sensor, removed by the fusion.")
panel("Drift rate", "timeseries", [
    (f'vibfuse_channel_drift_rate_meters_per_second_cubed{CH}', "{{channel}} drift rate"),
], 16, 8, unit="m/s³")
y += 8
panel("Degraded (low-rate stream missing)", "state-timeline", [
    (f'vibfuse_channel_degraded{CH}', "{{channel}}"),
], 0, 8, mappings=DEGRADED, options=timeline_opts,
      thresholds=[{"color": "green", "value": None}, {"color": "orange", "value": 1}],
      desc="1 while the quartz stream is missing and the last drift model corrects the piezo.")
panel("Sensor health: source connection", "state-timeline", [
    ('vibfuse_source_connected', "{{source}}"),
], 8, 8, mappings=CONNECTED, options=timeline_opts,
      thresholds=[{"color": "red", "value": None}, {"color": "green", "value": 1}])
panel("Sensor health: innovations, gaps, bad input", "timeseries", [
    (f'vibfuse_channel_innovation_rms_meters_per_second_squared{CH}', "{{channel}} innovation RMS (m/s²)"),
    (f'rate(vibfuse_channel_gaps_total{CH}[5m])', "{{channel}} {{stream}} gaps/s"),
    ('rate(vibfuse_source_bad_input_total[5m])', "{{source}} bad input/s"),
    ('rate(vibfuse_source_errors_total[5m])', "{{source}} errors/s"),
], 16, 8, desc="A growing innovation RMS means the two sensors disagree more than the model "
               "expects (sensor fault, mounting); gaps and bad input come from the DAQ link.")
y += 8
panel("Shaft speed", "timeseries", [
    (f'vibfuse_shaft_speed_hz{CH}', "{{channel}}"),
], 0, 12, unit="hertz",
      desc="Shaft speed of each window: configured, or measured from the spectrum near the "
           "nominal speed (indicators.speed_search); gaps: no running-speed line was found. "
           "Order bands and bearing defect frequencies follow it.")
panel("Alarm acknowledgements (1 h)", "timeseries", [
    (f'increase(vibfuse_alarm_acknowledgements_total{CH}[1h])', "{{channel}}"),
], 12, 12, desc="Operator acknowledgements (POST /api/v1/alarms/ack) applied per channel.")
y += 8

# ---- daemon ----
row("Daemon health")
panel("Drops", "timeseries", [
    ('sum by (channel, reason) (rate(vibfuse_channel_samples_dropped_total[5m]))', "channel {{channel}} {{reason}}"),
    ('sum by (stream) (rate(vibfuse_stream_dropped_samples_total[5m]))', "acquisition ring {{stream}}"),
    ('sum by (publisher) (rate(vibfuse_publisher_dropped_blocks_total[5m])) * 512', "publisher {{publisher}} (samples)"),
    ('rate(vibfuse_wavestream_blocks_total{outcome="dropped"}[5m]) * 512', "slow stream clients (samples)"),
    ('rate(vibfuse_recorder_lost_samples_total[5m])', "recorder write errors"),
], 0, 8, unit="short", desc="Samples per second lost anywhere; should be 0.")
panel("Ring fill", "timeseries", [
    ('vibfuse_stream_queue_fill_ratio', "acquisition {{stream}}"),
    ('vibfuse_publisher_queue_fill_ratio', "publisher {{publisher}}"),
], 8, 8, unit="percentunit", minv=0, maxv=1)
panel("Fusion loop time", "timeseries", [
    ('histogram_quantile(0.99, sum by (le) (rate(vibfuse_fusion_block_duration_seconds_bucket[5m])))', "block p99"),
    ('histogram_quantile(0.5, sum by (le) (rate(vibfuse_fusion_block_duration_seconds_bucket[5m])))', "block p50"),
    ('vibfuse_fusion_delay_seconds', "delay {{channel}}"),
], 16, 8, unit="s")
y += 8
panel("Restarts and reloads (1 h)", "timeseries", [
    ('increase(vibfuse_source_restarts_total[1h])', "source {{source}}"),
    ('increase(vibfuse_publisher_restarts_total[1h])', "publisher {{publisher}}"),
    ('increase(vibfuse_config_reloads_total[1h])', "reload {{result}}"),
], 0, 8)
panel("Waveform streaming", "timeseries", [
    ('vibfuse_wavestream_clients', "clients"),
    ('rate(vibfuse_wavestream_connections_total{outcome="refused"}[5m])', "refused/s"),
    ('rate(vibfuse_wavestream_protocol_errors_total[5m])', "protocol errors/s"),
    ('sum by (status) (rate(vibfuse_http_api_requests_total[5m]))', "HTTP API {{status}}/s"),
], 8, 8)
panel("Recorder", "timeseries", [
    ('vibfuse_recorder_bytes', "recordings on disk"),
], 16, 8, unit="bytes", overrides=[])
y += 8
panel("Recorder files and events (1 h)", "timeseries", [
    ('increase(vibfuse_recorder_files_total[1h])', "files {{action}}"),
    ('increase(vibfuse_recorder_events_total[1h])', "event captures"),
    ('increase(vibfuse_recorder_triggers_total[1h])', "triggers {{outcome}}"),
    ('increase(vibfuse_recorder_write_errors_total[1h])', "write errors"),
], 0, 12)
panel("Fusion heartbeat", "stat", [
    ('rate(vibfuse_fusion_loops_total[1m])', "loops/s"),
], 12, 12, thresholds=[{"color": "red", "value": None}, {"color": "green", "value": 1}],
      options={"reduceOptions": {"calcs": ["lastNotNull"]}, "colorMode": "background"},
      desc="Passes of the fusion loop per second; red when the loop has stopped.")

dash = {
    "uid": "vibfuse-overview", "title": "vibfuse: vibration condition monitoring",
    "tags": ["vibfuse"], "timezone": "utc", "schemaVersion": 39, "version": 1,
    "refresh": "10s", "time": {"from": "now-1h", "to": "now"},
    "templating": {"list": [{
        "name": "channel", "label": "channel", "type": "query", "datasource": DS,
        "query": {"query": "label_values(vibfuse_channel_degraded, channel)", "refId": "ch"},
        "definition": "label_values(vibfuse_channel_degraded, channel)",
        "includeAll": True, "multi": True, "allValue": ".*", "refresh": 2,
        "current": {"text": "All", "value": "$__all"}}]},
    "annotations": {"list": [{
        "name": "alarm transitions", "datasource": DS, "enable": True, "iconColor": "red",
        "expr": 'changes(vibfuse_alarm_transitions_total{channel=~"$channel"}[1m]) > 0',
        "titleFormat": "alarm {{alarm}} on {{channel}}"}]},
    "panels": panels,
}
out = pathlib.Path(__file__).with_name("dashboards") / "vibfuse.json"
out.parent.mkdir(exist_ok=True)
out.write_text(json.dumps(dash, indent=2) + "\n")
print(f"wrote {out} ({len(panels)} panels)")
