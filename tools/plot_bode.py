#!/usr/bin/env python3
"""Draws the Bode plot of a run-up / coast-down table of the `orders` publisher (docs/orders.md;
Debian python3-matplotlib): amplitude and phase of every tracked order against speed, the
critical speeds marked, and optionally the mine-runup rotor's SDOF formula for comparison.

    tools/plot_bode.py fan-run_up-20261217T031800Z.json docs/img/bode.png [--rotor]
"""
import json
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def rotor(f):
    """The mine-runup rotor's 1x (docs/scenarios.md): amplitude m/s^2, lag degrees."""
    fn, zeta, peak, beta = 12.5, 0.05, 2.0, 30.0
    r = f / fn
    d = math.hypot(1 - r * r, 2 * zeta * r)
    return 2 * zeta * peak * r ** 4 / d, (beta + math.degrees(math.atan2(2 * zeta * r, 1 - r * r))
                                          + 180.0) % 360.0


def main(src, out, with_rotor):
    t = json.load(open(src))
    rows = sorted(t["rows"], key=lambda r: r["speed_hz"])
    f = [r["speed_hz"] for r in rows]
    fig, (ax_a, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 6.0))
    for k, order in enumerate(t["orders"]):
        amp = [r["amplitude_m_s2"][k] for r in rows]
        ph = [r["phase_deg"][k] for r in rows]
        ax_a.plot(f, amp, lw=1.2, label="%gx (measured)" % order)
        ax_p.plot(f, ph, ".", ms=2, label="%gx" % order)
    if with_rotor:
        ax_a.plot(f, [rotor(x)[0] for x in f], "k:", lw=1.2, label="1x SDOF formula")
        ax_p.plot(f, [rotor(x)[1] for x in f], "k:", lw=1.2, label="1x SDOF formula")
    for res in t["resonances"]:
        for ax in (ax_a, ax_p):
            ax.axvline(res["critical_speed_hz"], color="tab:red", lw=0.8, ls="--")
        ax_a.annotate("critical %.2f Hz (%gx, zeta %.3f)" % (res["critical_speed_hz"], res["order"],
                                                           res["damping_ratio"]),
                      (res["critical_speed_hz"], res["peak_amplitude_m_s2"]),
                      textcoords="offset points", xytext=(8, -4), fontsize=8, color="tab:red")
    ax_a.set_yscale("log")
    ax_a.set_ylabel("amplitude (peak), m/s²")
    ax_a.legend(fontsize=8)
    ax_a.set_title("%s: %s" % (t["channel"], t["direction"].replace("_", "-")))
    ax_p.set_ylabel("phase lag from keyphasor, °")
    ax_p.set_ylim(0, 360)
    ax_p.set_yticks(range(0, 361, 90))
    ax_p.set_xlabel("shaft speed, Hz")
    for ax in (ax_a, ax_p):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], "--rotor" in sys.argv[3:])
