#!/usr/bin/env python3
"""Draws the fusion figures of docs/fusion.md from the benches' JSON (Debian python3-matplotlib).

    vibfuse-bench noise-floor --json > nf.json
    vibfuse-bench response --json > resp.json
    tools/plot_fusion.py nf.json resp.json docs/img

writes noise_floor.png (error PSD of each method against the piezo floor, the referred quartz
floor and their combination) and response.png (gain and delay against frequency).
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def noise_floor(path, out):
    data = json.load(open(path))
    cases = data["cases"]
    fig, axes = plt.subplots(1, len(cases), figsize=(6.5 * len(cases), 4.8), squeeze=False)
    for ax, case in zip(axes[0], cases):
        first = case["methods"][0]
        f = first["freq_hz"]
        ax.axhline(first["piezo_floor"], color="tab:gray", lw=1.2, ls="--", label="piezo floor")
        quartz = [q if q is not None else float("nan") for q in first["quartz_floor"]]
        ax.plot(f, quartz, color="tab:brown", lw=1.2, ls="--", label="quartz floor (referred)")
        ax.plot(f, first["combination"], color="black", lw=1.5, ls=":", label="optimal combination")
        for m in case["methods"]:
            ax.plot(m["freq_hz"], m["error_psd"], lw=1.0, label=m["method"])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(0.1, f[-1])
        lo = min(first["combination"]) / 3
        ax.set_ylim(lo, first["piezo_floor"] * 30)
        ax.set_xlabel("frequency, Hz")
        ax.set_ylabel("error PSD, (m/s²)²/Hz")
        ax.set_title(case["case"])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def response(path, out):
    data = json.load(open(path))
    fig, (ag, ad) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for c in data["chains"]:
        f = [p["freq_hz"] for p in c["points"]]
        ag.plot(f, [p["gain_db"] for p in c["points"]], marker=".", label=c["name"])
        ad.plot(f, [p["delay_samples"] for p in c["points"]], marker=".", label=c["name"])
    ag.set_xscale("log")
    ag.set_ylabel("gain, dB")
    ag.set_ylim(-3, 3)
    ad.set_ylabel("delay, samples")
    ad.set_ylim(-1, 2)
    ad.set_xlabel("frequency, Hz")
    for ax in (ag, ad):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    noise_floor(sys.argv[1], f"{sys.argv[3]}/noise_floor.png")
    response(sys.argv[2], f"{sys.argv[3]}/response.png")


if __name__ == "__main__":
    main()
