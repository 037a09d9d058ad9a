#!/usr/bin/env python3
"""Print the tables of docs/RESULTS.md from the evaluation files.

Reads, for each body B (Python standard library only):
  runs/B-{so3,lstm,node}/eval-{train,test}.json   rbd-eval --json
  out/results/B.int8.{train,test}.json            rbd-score --json (flight runtime)
and prints Markdown: the pixel-MSE table (the paper's Table 1 for our data),
the learned principal moments, and the count of bodies where ours beats both
baselines on test. Missing files show as "n/a".

Usage: scripts/results-table.py [--root DIR]

With --table1: Table 1 with the learned models (docs/RESULTS.md), from the
files under docs/results/table1/ that `./rbd reproduce --table1` collects
(--collect-table1 RUNS/table1/BODY --out DIR is that collection step).
"""
import argparse
import os

from result_files import BODIES, TITLES, cell, load, mse
import table1_results

from table1_results import PAPER_TEST


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=".", help="repository root (default: .)")
    ap.add_argument("--table1", action="store_true",
                    help="Table 1 with the learned models, from docs/results/table1/ (./rbd reproduce --table1)")
    ap.add_argument("--collect-table1", metavar="BODY_RUNS",
                    help="collect runs/table1/BODY's figures into --out (./rbd reproduce --table1 does this)")
    ap.add_argument("--out", help="with --collect-table1: the folder to write, e.g. docs/results/table1/prism")
    a = ap.parse_args()
    r = lambda *p: os.path.join(a.root, *p)
    if a.collect_table1:
        if not a.out:
            ap.error("--collect-table1 needs --out")
        written = table1_results.collect(a.collect_table1, a.out)
        print("results-table: %d runs' figures in %s (%s)" % (len(written), a.out, ", ".join(written)))
        return
    if a.table1:
        table1_results.table1(r("docs", "results", "table1"))
        print()
        table1_results.long_horizon(r("docs", "results", "table1"))
        return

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
