"""Tabulates the equal-time errors of run.sh's renders (see README.md beside this file).

usage: compare.py DIR

For each light count L with a reference (ref_L_h1.exr and ref_L_h2.exr, two independent
halves), every render KIND_L_SECONDS_SEED.exr is compared with the halves' mean: relMSE =
mean over pixels and RGB of (t - r)^2 / (r^2 + 0.01), less the reference's own (a quarter of
the halves' relMSE against each other), times the render's own seconds over the budget (so a
render that stopped early or late is compared at the budget, relMSE x time being constant for
an unbiased estimator). Prints one markdown row per light count, budget and renderer (the
median of the seeds), and the best peer's relMSE over restir-di's.
"""
import os
import re
import sys

import numpy as np
import OpenEXR

NAMES = {
    "rd": "restir-di, defaults",
    "mi": "Mitsuba 3 direct, power",
    "cy": "Cycles, light tree",
    "ppower": "restir path, power",
    "ptree": "restir path, tree",
}
PEERS = ("mi", "cy")


def load(path):
    for part in OpenEXR.File(path).parts:
        ch = part.channels
        if "RGB" in ch:
            return np.asarray(ch["RGB"].pixels, dtype=np.float64)
        if "R" in ch:
            return np.stack([np.asarray(ch[c].pixels, dtype=np.float64) for c in "RGB"], -1)
    raise SystemExit(path + ": no RGB channels")


def rel_mse(t, r, diff=None):
    """relMSE of `t` against `r`; of the difference `diff` at `r`'s pixels when given."""
    d = t - r if diff is None else diff
    return float(np.mean(d**2 / (r**2 + 0.01)))


def spp_and_seconds(base):
    """The samples per pixel and seconds of one render, from its log (and Cycles' EXR)."""
    log = open(base + ".log", errors="replace").read()
    peer = re.search(r"(mitsuba|cycles) spp (-?\d+) seconds ([\d.]+)", log)
    if peer and peer[1] == "cycles":
        # Cycles' render time without its scene synchronisation, "[H:]MM:SS.ss".
        value = OpenEXR.File(base + ".exr").header()["cycles.ViewLayer.render_time"]
        value = value.decode() if isinstance(value, bytes) else value
        seconds = 0.0
        for part in value.split(":"):
            seconds = 60 * seconds + float(part)
        return int(peer[2]), seconds
    if peer:
        return int(peer[2]), float(peer[3])
    ours = re.search(r"(\d+) spp in ([\d.]+) s", log)
    if not ours:
        raise SystemExit(base + ".log: no samples-and-seconds line (did the render fail?)")
    return int(ours[1]), float(ours[2])


def main():
    os.chdir(sys.argv[1])
    files = sorted(os.listdir("."))
    lights = sorted({m[1] for f in files if (m := re.match(r"ref_(\w+)_h1\.exr$", f))}, key=lambda s: (len(s), s))
    print("| lights | budget | renderer | relMSE | spp | seconds | mean / reference | seeds |")
    print("|---:|---:|:---|---:|---:|---:|---:|:---|")
    summary = []
    refs = []
    for light in lights:
        h1, h2 = load(f"ref_{light}_h1.exr"), load(f"ref_{light}_h2.exr")
        ref = 0.5 * (h1 + h2)
        own = rel_mse(None, ref, diff=h1 - h2) / 4
        budgets = sorted({int(m[1]) for f in files if (m := re.match(rf"\w+?_{light}_(\d+)_\d+\.exr$", f))})
        for budget in budgets:
            best = {}
            for kind in NAMES:
                runs = []
                for f in files:
                    if not re.match(rf"{kind}_{light}_{budget}_\d+\.exr$", f):
                        continue
                    t = load(f)
                    spp, seconds = spp_and_seconds(f[:-4])
                    e = (rel_mse(t, ref) - own) * seconds / budget
                    runs.append((e, spp, seconds, t.mean() / ref.mean()))
                if not runs:
                    continue
                runs.sort()
                e, spp, seconds, ratio = runs[len(runs) // 2]
                best[kind] = e
                seeds = ", ".join(f"{r[0]:.2e}" for r in runs)
                print(f"| {light} | {budget} s | {NAMES[kind]} | {e:.3e} | {spp} | {seconds:.2f} | {ratio:.4f} | {seeds} |")
            peers = [best[k] for k in PEERS if k in best]
            if "rd" in best and peers:
                summary.append(f"{light}, {budget} s: best peer / restir-di = {min(peers) / best['rd']:.1f}x")
        refs.append(f"reference, {light} lights: own relMSE {own:.3e}")
    print()
    print("\n".join(refs + summary))


if __name__ == "__main__":
    main()
