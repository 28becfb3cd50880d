#!/usr/bin/env python3
"""Checks of docker/ without a container engine (none runs on the build machines): the container
config is the shipped simulated example with every listener on 0.0.0.0, vibfused accepts it, and
the Dockerfile's EXPOSE, compose's published ports and Prometheus' scrape target all name the
ports the config listens on. `docker compose config` also validates compose.yaml where the
compose plugin is installed (it is not on the build machines; the reading checks still run).

Usage: docker_files_test.py VIBFUSED [unittest args]
"""
import os
import re
import shutil
import subprocess
import tempfile
import sys
import unittest

import yaml

VIBFUSED = None
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def load(rel):
    with open(os.path.join(ROOT, rel)) as f:
        return yaml.safe_load(f)


def listeners(cfg):
    """Every host:port the config makes vibfused listen on, by what listens."""
    out = {"http": cfg["http"]["listen"]}
    for p in cfg["outputs"].get("publishers") or []:
        if p["type"] == "stream":
            s = p.get("settings") or {}
            # The stream publisher's defaults (docs/streaming.md) apply when a key is absent.
            out[p["name"] + ".listen"] = s.get("listen", "127.0.0.1:7878")
    return out


def port(hostport):
    return int(hostport.rsplit(":", 1)[1])


class DockerFilesTest(unittest.TestCase):
    def setUp(self):
        self.docker_cfg = load("docker/vibfused.yaml")
        self.example = load("config/examples/simulated.yaml")

    def test_config_is_the_example_on_all_interfaces(self):
        # Same pipeline: sources, streams, channels, logging and the publisher set.
        for key in ("sources", "streams", "channels", "logging"):
            self.assertEqual(self.docker_cfg[key], self.example[key], key)
        pubs = lambda c: [(p["name"], p["type"]) for p in c["outputs"]["publishers"]]
        self.assertEqual(pubs(self.docker_cfg), pubs(self.example))
        self.assertTrue(pubs(self.docker_cfg), "the example has publishers")
        # Same ports, but every listener on all interfaces of the container network.
        ex, dk = listeners(self.example), listeners(self.docker_cfg)
        self.assertEqual(sorted(ex), sorted(dk))
        for name, hp in dk.items():
            self.assertEqual(hp.rsplit(":", 1)[0], "0.0.0.0", name)
            self.assertEqual(port(hp), port(ex[name]), name)

    def test_vibfused_accepts_it(self):
        p = subprocess.run([VIBFUSED, "--check-config", os.path.join(ROOT, "docker/vibfused.yaml")],
                           capture_output=True, text=True, timeout=30)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn(": OK: ", p.stdout)

    def test_ports_exposed_published_and_scraped(self):
        ports = {port(hp) for hp in listeners(self.docker_cfg).values()}
        with open(os.path.join(ROOT, "docker/Dockerfile")) as f:
            dockerfile = f.read()
        exposed = set()
        for line in re.findall(r"^EXPOSE\s+(.+)$", dockerfile, re.M):
            exposed |= {int(x.split("/")[0]) for x in line.split()}
        self.assertEqual(exposed, ports)
        # The config the image runs is the one checked here.
        self.assertIn("COPY docker/vibfused.yaml /etc/vibfuse/vibfused.yaml", dockerfile)
        compose = load("docker/compose.yaml")
        published = {}
        for spec in compose["services"]["vibfused"]["ports"]:
            host_ip, host_port, container_port = spec.split(":")
            published[int(container_port)] = (host_ip, int(host_port))
        self.assertEqual(set(published), ports)
        for p, (ip, hp) in published.items():
            self.assertEqual(ip, "127.0.0.1", "published on loopback only: %d" % p)
            self.assertEqual(hp, p)
        prom = load("docker/prometheus.yml")
        targets = [t for sc in prom["scrape_configs"] for s in sc["static_configs"]
                   for t in s["targets"]]
        self.assertIn("vibfused:%d" % port(self.docker_cfg["http"]["listen"]),
                      targets)

    def test_compose_config_where_the_client_allows(self):
        # No engine here, but compose validates a file without one: the docker CLI plugin when
        # present, else Debian's docker-compose (installed by tools/install-deps.sh test).
        docker = shutil.which("docker")
        if docker is not None and subprocess.run(
                [docker, "compose", "version"], capture_output=True, timeout=30).returncode == 0:
            compose = [docker, "compose"]
        else:
            legacy = shutil.which("docker-compose")
            self.assertIsNotNone(legacy, "neither 'docker compose' nor docker-compose installed "
                                 "(tools/install-deps.sh test installs docker-compose)")
            compose = [legacy]

        def check(path):
            return subprocess.run(compose + ["-f", path, "config", "--quiet"],
                                  capture_output=True, text=True, timeout=60)

        p = check(os.path.join(ROOT, "docker/compose.yaml"))
        self.assertEqual(p.returncode, 0, p.stderr)
        # The check can fail: the same file with a misspelt service key is refused.
        with open(os.path.join(ROOT, "docker/compose.yaml")) as f:
            text = f.read()
        with tempfile.TemporaryDirectory() as d:
            bad = os.path.join(d, "compose.yaml")
            with open(bad, "w") as f:
                f.write(text.replace("    image:", "    imagee:", 1))
            self.assertNotEqual(text.count("    image:"), 0)
            p = check(bad)
            self.assertNotEqual(p.returncode, 0, "a misspelt key passed: " + p.stdout)


if __name__ == "__main__":
    VIBFUSED = os.path.abspath(sys.argv[1])
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
