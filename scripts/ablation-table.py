#!/usr/bin/env python3
"""Print the HGN and ablation tables of docs/RESULTS.md from the evaluation files.

Reads, for each body B (Python standard library only):
  runs/B-abl-{all,dyn,dyn-ae,dyn-latent}/eval-test.json   ./rbd ablation (so3, one loss preset each)
  runs/B-hgn/eval-test.json                                ./rbd ablation (hgn)
  runs/B-{so3,lstm,node}/eval-test.json                    ./rbd reproduce --recipe paper (the shipped budget)
  runs/*/ablation.log                                      windows per second of each run
and prints Markdown: the test pixel MSE x1e3 (mean +- std over trajectories)
of HGN beside the other models, the ablation table (the paper's appendix
table, test column, for our data) and the training throughput of each run.
Missing files show as "n/a".

Usage: scripts/ablation-table.py [--root DIR]
"""
import argparse
import os
import re

from result_files import BODIES, TITLES, cell, load, mse

PRESETS = ["all", "dyn", "dyn-ae", "dyn-latent"]
PRESET_TITLES = ["L_total", "L_dyn", "L_dyn + L_ae", "L_dyn + L_latent"]
# The paper's Table 1, test column, x1e3: ours and HGN.
PAPER_OURS_HGN = {
    "prism": (2.71, 7.80),
    "cube": (3.97, 18.69),
    "prism-nonuniform": (6.61, 8.33),
    "cube-nonuniform": (4.85, 18.14),
    "calipso": (0.87, 1.34),
    "cloudsat": (0.65, 1.66),
}
# The paper's ablation table, test column, x1e3, in the order of PRESETS (None: not reported).
PAPER_ABLATION = {
    "prism": (3.05, 3.74, 3.85, 5.09),
    "cube": (4.62, 5.87, 6.95, 2.80),
    "prism-nonuniform": (7.07, 3.89, 3.66, 5.09),
    "cube-nonuniform": (5.65, 5.93, None, 8.64),
    "calipso": (1.19, 1.85, 1.62, 0.54),
    "cloudsat": (1.56, 1.39, 1.40, 0.28),
}


def throughput(run_dir):
    """Windows per second that rbd-train printed in the run's ablation.log, or None."""
    try:
        with open(os.path.join(run_dir, "ablation.log")) as f:
            m = re.search(r"rbd-train: ([0-9.]+) windows/s", f.read())
    except OSError:
        return None
    return float(m.group(1)) if m else None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=".", help="repository root (default: .)")
    a = ap.parse_args()
    runs = os.path.join(a.root, "runs")

    print("HGN beside the other models (test, 30-step pixel MSE x1e3):\n")
    print("| body | ours | LSTM | Neural ODE | HGN | HGN / ours | paper: ours | paper: HGN |")
    print("|---|---|---|---|---|---|---|---|")
    for b in BODIES:
        v = {m: mse(load(os.path.join(runs, "%s-%s" % (b, m), "eval-test.json"))) for m in ("so3", "lstm", "node", "hgn")}
        present = [x[0] for x in v.values() if x is not None]
        best = min(present) if present else None
        ratio = "%.2f" % (v["hgn"][0] / v["so3"][0]) if v["hgn"] and v["so3"] else "n/a"
        row = [TITLES[b]] + [cell(v[m], v[m] is not None and v[m][0] == best) for m in ("so3", "lstm", "node", "hgn")]
        row += [ratio, "%.2f" % PAPER_OURS_HGN[b][0], "%.2f" % PAPER_OURS_HGN[b][1]]
        print("| " + " | ".join(row) + " |")

    print("\nAblation of the losses, so3 (test, 30-step pixel MSE x1e3; the paper's test figure in brackets):\n")
    print("| body | " + " | ".join(PRESET_TITLES) + " |")
    print("|---|" + "---|" * len(PRESETS))
    wins = {p: 0 for p in PRESETS}
    for b in BODIES:
        v = [mse(load(os.path.join(runs, "%s-abl-%s" % (b, p), "eval-test.json"))) for p in PRESETS]
        present = [x[0] for x in v if x is not None]
        best = min(present) if present else None
        cells = []
        for i, p in enumerate(PRESETS):
            is_best = v[i] is not None and v[i][0] == best
            if is_best:
                wins[p] += 1
            paper = PAPER_ABLATION[b][i]
            cells.append("%s (%s)" % (cell(v[i], is_best), "–" if paper is None else "%.2f" % paper))
        print("| %s | %s |" % (TITLES[b], " | ".join(cells)))
    print("\nLowest on: " + ", ".join("%s %d" % (t, wins[p]) for p, t in zip(PRESETS, PRESET_TITLES)))

    print("\nTraining throughput of each run (windows/s, 1 thread, two runs at a time):\n")
    print("| body | " + " | ".join(PRESET_TITLES) + " | HGN |")
    print("|---|" + "---:|" * (len(PRESETS) + 1))
    for b in BODIES:
        dirs = ["%s-abl-%s" % (b, p) for p in PRESETS] + ["%s-hgn" % b]
        t = [throughput(os.path.join(runs, d)) for d in dirs]
        print("| %s | %s |" % (TITLES[b], " | ".join("n/a" if x is None else "%.1f" % x for x in t)))


if __name__ == "__main__":
    main()
