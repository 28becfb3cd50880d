# vibfused in a container: build stage compiles on Debian 12 with the same package list as CI
# (tools/install-deps.sh), runtime stage carries only the shared libraries it links.
# Build from the repository root:  docker build -f docker/Dockerfile -t vibfused .
FROM debian:12 AS build
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
COPY tools/install-deps.sh tools/install-deps.sh
RUN apt-get update -q && tools/install-deps.sh build && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DVIBFUSE_BUILD_TESTS=OFF -DVIBFUSE_BUILD_BENCH=OFF \
 && cmake --build /build --target vibfused -j"$(nproc)" \
 && strip /build/bin/vibfused

# The runtime base: the shared libraries vibfused links and its unprivileged user.
FROM debian:12-slim AS runtime-base
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends \
      libyaml-cpp0.7 libspdlog1.10 libfmt9 libprometheus-cpp-core1.0 \
      libmodbus5 libsystemd0 libboost-system1.74.0 libssl3 libmosquitto1 ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --no-create-home --shell /usr/sbin/nologin vibfuse
COPY docker/vibfused.yaml /etc/vibfuse/vibfused.yaml
# 9787 HTTP (web UI, metrics, API, live view), 7878 fused-waveform TCP stream. The container
# listens on all interfaces (docker/vibfused.yaml) so Prometheus in the compose network can
# scrape it; the host publishes them on loopback only (compose.yaml).
EXPOSE 9787 7878
ENTRYPOINT ["/usr/bin/vibfused"]
CMD ["--config", "/etc/vibfuse/vibfused.yaml"]

# The image from a vibfused already built on a Debian 12 host (CI: tools/ci-container.sh, so the
# daemon is not compiled twice): `--target prebuilt` with build/bin/vibfused in the context.
FROM runtime-base AS prebuilt
COPY build/bin/vibfused /usr/bin/vibfused
USER vibfuse

# The default target: compiled in the build stage above.
FROM runtime-base AS runtime
COPY --from=build /build/bin/vibfused /usr/bin/vibfused
USER vibfuse
