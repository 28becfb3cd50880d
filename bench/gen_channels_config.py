#!/usr/bin/env python3
"""Writes a vibfused configuration with N simulated channels (2 N streams), for timing
`vibfused --check-config` against the number of channels (bench/RESULTS.md, "Configuration
check").

Usage: bench/gen_channels_config.py N OUT.yaml
"""
import sys


def main():
    n = int(sys.argv[1])
    out = []
    out.append("sources:\n  - name: sim\n    type: simulated\n    settings:\n"
               "      speed: realtime\n      channels:\n")
    for i in range(n):
        out.append("        - {piezo_stream: p%d, quartz_stream: q%d, "
                   "scenario: {name: mine, seed: %d}}\n" % (i, i, i + 1))
    out.append("streams:\n")
    for i in range(n):
        out.append("  - {name: p%d, unit: m/s2, rate_hz: 25600}\n" % i)
        out.append("  - {name: q%d, unit: m/s2, rate_hz: 200}\n" % i)
    out.append("channels:\n")
    for i in range(n):
        out.append("  - name: ch%d\n    high: p%d\n    low: q%d\n    ratio: 128\n"
                   "    labels: {machine: m%d, point: de, axis: radial}\n" % (i, i, i, i // 4))
    with open(sys.argv[2], "w") as f:
        f.write("".join(out))


if __name__ == "__main__":
    main()
