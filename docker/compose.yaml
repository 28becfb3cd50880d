# vibfused on simulated sensors plus a Prometheus scraping it, Grafana, and an MQTT broker for
# the fleet uplink (docs/mqtt.md; the uplink publisher is commented out in docker/vibfused.yaml).
#   docker compose -f docker/compose.yaml up --build
# Prometheus UI: http://127.0.0.1:9090 ; vibfused web UI http://127.0.0.1:9787/ , metrics
# http://127.0.0.1:9787/metrics , API /api/v1/ (docs/http.md); waveforms: tcp://127.0.0.1:7878
services:
  vibfused:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: vibfused:latest
    restart: on-failure
    ports:
      - "127.0.0.1:9787:9787"   # HTTP: web UI, metrics, API, live view
      - "127.0.0.1:7878:7878"   # fused-waveform TCP stream (vibfuse-tap)
    stop_grace_period: 5s
  prometheus:
    image: prom/prometheus:v2.53.0
    depends_on: [vibfused]
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
    ports:
      - "127.0.0.1:9090:9090"
  # Grafana with the vibfuse dashboard (files owned by docker/grafana/, see docs/streaming.md).
  # UI: http://127.0.0.1:3000 (anonymous viewer; admin/admin to edit).
  grafana:
    image: grafana/grafana-oss:10.4.2
    depends_on: [prometheus]
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/vibfuse.json
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    ports:
      - "127.0.0.1:3000:3000"
  # MQTT broker for the fleet uplink (docs/mqtt.md, docs/fleet.md): anonymous, for a local demo
  # only. mosquitto_sub: docker compose exec mosquitto mosquitto_sub -t 'vibfuse/#' -v
  mosquitto:
    image: eclipse-mosquitto:2.0.18
    volumes:
      - ./mosquitto.conf:/mosquitto/config/mosquitto.conf:ro
    ports:
      - "127.0.0.1:1883:1883"
