#!/usr/bin/env python3
"""Print the tables of docs/RESULTS.md from the evaluation files.

Reads, for each body B (Python standard library only):
  runs/B-{so3,lstm,node}/eval-{train,test}.json   rbd-eval --json
  out/results/B.int8.{train,test}.json            rbd-score --json (flight runtime)
and prints Markdown: the pixel-MSE table (the paper's Table 1 for our data),
the learned principal moments, and the count of bodies where ours beats both
baselines on test. Missing files show as "n/a".

Usage: scripts/results-table.py [--root DIR]
"""
import argparse
import os

from result_files import BODIES, TITLES, cell, load, mse

# The paper's Table 1, test column, x1e3 (ours, LSTM, Neural ODE).
PAPER_TEST = {
    "prism": (2.71, 3.47, 4.00),
    "cube": (3.97, 21.64, 9.43),
    "prism-nonuniform": (6.61, 4.52, 4.75),
    "cube-nonuniform": (4.85, 7.51, 7.94),
    "calipso": (0.87, 0.65, 0.71),
    "cloudsat": (0.65, 0.93, 0.66),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=".", help="repository root (default: .)")
    a = ap.parse_args()
    r = lambda *p: os.path.join(a.root, *p)

    print("| body | ours, LibTorch, train | ours, LibTorch, test | ours, runtime int8, train | "
          "ours, runtime int8, test | LSTM, train | LSTM, test | Neural ODE, train | Neural ODE, test | "
          "hold frame 1, test | ours / best baseline, test | paper test: ours / LSTM / NODE | paper: ours / best baseline |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    wins, scored = 0, 0
    moments = []
    for b in BODIES:
        ev = {(m, s): load(r("runs", "%s-%s" % (b, m), "eval-%s.json" % s))
              for m in ("so3", "lstm", "node") for s in ("train", "test")}
        rt = {s: load(r("out", "results", "%s.int8.%s.json" % (b, s))) for s in ("train", "test")}
        test = {m: mse(ev[(m, "test")]) for m in ("so3", "lstm", "node")}
        best = None
        if all(test.values()):
            scored += 1
            best = min(test, key=lambda m: test[m][0])
            if best == "so3":
                wins += 1
        row = [TITLES[b],
               cell(mse(ev[("so3", "train")])), cell(test["so3"], best == "so3"),
               cell(mse(rt["train"])), cell(mse(rt["test"])),
               cell(mse(ev[("lstm", "train")])), cell(test["lstm"], best == "lstm"),
               cell(mse(ev[("node", "train")])), cell(test["node"], best == "node"),
               "%.2f" % rt["test"]["hold_frame_1_pixel_mse_x1e3"]["mean"] if rt["test"] else "n/a",
               "%.2f" % (test["so3"][0] / min(test["lstm"][0], test["node"][0])) if best else "n/a",
               "%.2f / %.2f / %.2f" % PAPER_TEST[b],
               "%.2f" % (PAPER_TEST[b][0] / min(PAPER_TEST[b][1], PAPER_TEST[b][2]))]
        print("| " + " | ".join(row) + " |")
        so3 = ev[("so3", "test")]
        # Reports of runs without a J or a rotation latent (hgn) hold null there.
        if so3 is not None and so3["principal_moments"] and so3["latent_attitude_error_deg"]:
            pm = so3["principal_moments"]
            att = so3["latent_attitude_error_deg"]["encoder"]["mean"]
            moments.append((TITLES[b], pm["learned"], pm["true"], pm["max_rel_error"], att))
    print()
    print("ours has the lowest test error on %d of %d bodies" % (wins, scored))
    print()
    print("| body | learned moments | true moments | max relative error | latent attitude error (test, mean) |")
    print("|---|---|---|---|---|")
    for title, learned, true, err, att in moments:
        print("| %s | %s | %s | %.0f %% | %.0f° |" % (title, " / ".join("%.3f" % x for x in learned),
                                                   " / ".join("%.3f" % x for x in true), 100 * err, att))


if __name__ == "__main__":
    main()
