#!/usr/bin/env python3
"""Write models/README.md from the shipped models' runs and reports.

For each body B it reads the run named in models/B.report.json ("run":
runs/B-so3 for the paper's recipe, runs/B-so3-chart for the label-free chart
recipe, runs/B-so3-from-SOURCE for a run started from a look-alike body's),
its config.json, metrics.jsonl or learning_curve.jsonl and eval-test.json,
data/B/meta.json and the report (Python standard library only), and prints one section with the dataset, the training time, the
evaluation and the quantisation report.

Usage: scripts/models-readme.py > models/README.md
       scripts/models-readme.py --body B   (B's section only)
       scripts/models-readme.py --update-quantisation B ...   (only B's quantisation table, from its report)
       scripts/models-readme.py --update B [B ...]
           (rewrites the header and B's sections of models/README.md in place,
           keeping the others: for a machine without the other bodies' runs)
"""
import json
import os
import sys

BODIES = ["cube", "prism", "cube-nonuniform", "prism-nonuniform", "calipso", "cloudsat"]
MACHINE = ("this project's 2-core reference machine (Debian 12, AMD EPYC, 2 vCPUs, CPU only, "
           "LibTorch 1.13 from Debian)")


def load(path):
    with open(path) as f:
        return json.load(f)


def metrics(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def dataset_line(b, meta, rep):
    return ("- Dataset `data/%s`: %d trajectories × %d frames, Δt = %g s, seed %s, |Π₀| = %g; "
            "J source: %s. Hash `%s` (recorded in the model's provenance)."
            % (b, meta["n"], meta["steps"] + 1, meta["dt"], meta.get("seed"), meta["initial_conditions"]["pi_norm"],
               meta.get("J_source", "?"), rep["dataset_hash"]))


def moments_text(ev):
    pm = ev["principal_moments"]
    return "%s against the true %s (max relative error %.1f %%)" % (
        " / ".join("%.3f" % x for x in pm["learned"]), " / ".join("%.3f" % x for x in pm["true"]),
        100 * pm["max_rel_error"])


def relabel_report(cfg):
    """rbd-relabel's chart.json beside the run's chart, or None for rbd-chart's."""
    if not cfg.get("chart"):
        return None
    path = os.path.join(os.path.dirname(cfg["chart"]["path"]), "chart.json")
    if not os.path.exists(path):
        return None
    report = load(path)
    return report if report.get("format") == "rbd-relabel" else None


def relpath(path):
    return os.path.relpath(path) if os.path.isabs(path) else path


def recipe_text(cfg):
    lr_inertia = cfg.get("lr_inertia", 0.0)
    j_rate = ("J at its own learning rate %g (`--lr-inertia`)" % lr_inertia if lr_inertia > 0
              else "J at the stages' learning rate (`--lr-inertia 0`)")
    relabel = relabel_report(cfg)
    if relabel:
        kept = os.path.join(os.path.dirname(cfg["chart"]["path"]), "model.f32.rbdm")  # the recipe's copy
        model = kept if os.path.exists(kept) else relabel["model"]
        return ("the relabel round: `rbd-relabel` of the model before it, `%s` (trajectories fitted through its "
                "encodings, windows of %d frames), a new encoder and decoder trained against that chart in `%s`, "
                "then this run from it with the schedule `%s`, %s, %s"
                % (relpath(model), relabel["options"]["window"], relpath(cfg["init_from"]["run"]),
                   cfg["schedule"], j_rate,
                   "J starting at that model's J (`--init-inertia-from`), the J of the chart's latent frame"
                   if cfg.get("init_inertia_from") else "J from the encoder run's random start"))
    if cfg.get("chart"):
        return ("the label-free chart recipe (`rbd-chart`, then `rbd-train --chart` with the schedule `%s`, %s)"
                % (cfg["schedule"], j_rate))
    return ("from the label-free run `%s` of a body that looks the same (`rbd-train --init-from`, its networks "
            "and J; its own training is not counted here), the schedule `%s`, %s"
            % (relpath(cfg["init_from"]["run"]), cfg["schedule"], j_rate))


def pixel_text(ev):
    mse = ev["pixel_mse_x1e3"]
    if mse["mean"] is None:
        # rbd-eval's LibTorch rollout has no rate bound: a pair of frames the
        # encoder flipped gives a rate that overflows (the runtime refuses it).
        return "not finite (a two-frame rollout diverged; rbd-score, which refuses such pairs, scores the rest)"
    refused = ev.get("trajectories_refused") or []
    left_out = (" (%d more left out: the flight runtime refuses their two-frame rate, as rbd-score does)" % len(refused)
                if refused else "")
    return "**%.2f ± %.2f**%s" % (mse["mean"], mse["std"], left_out)


def recipe_training_lines(b, run, cfg, ev, checkpoint):
    # The training up to the exported checkpoint: the epochs of metrics.jsonl
    # up to the last best one (best) or all of them (last).
    epochs = metrics(os.path.join(run, "metrics.jsonl"))
    if checkpoint == "best":
        end = [e for e in epochs if e.get("best")][-1]["epoch"]
        epochs = [e for e in epochs if e["epoch"] <= end]
    train_s = sum(e["train_seconds"] for e in epochs)
    windows = sum(e["windows_per_s"] * e["train_seconds"] for e in epochs)
    threads = sorted({e["threads"] for e in epochs})
    enc = ev["latent_attitude_error_deg"]["encoder"]
    before = []
    if relabel_report(cfg):
        first = metrics(os.path.join(cfg["init_from"]["run"], "metrics.jsonl"))
        before = ["- The relabel round's encoder run: %d epochs, %s windows, %.1f minutes of training before this run."
                  % (first[-1]["epoch"], format(int(round(sum(e["windows_per_s"] * e["train_seconds"] for e in first))), ","),
                     sum(e["train_seconds"] for e in first) / 60.0)]
    return before + [
        "- Training: %s; the exported `checkpoint_%s.pt` is epoch %d, after %s windows and %.1f minutes of "
        "training, %s thread(s), batch %d, seed %d, on %s."
        % (recipe_text(cfg), checkpoint, epochs[-1]["epoch"], format(int(round(windows)), ","),
           train_s / 60.0, "/".join(str(t) for t in threads), cfg["batch"], cfg["seed"], MACHINE),
        "- Evaluation (`rbd-eval --checkpoint %s`, LibTorch, %d test trajectories, from frames 0 and 1): "
        "pixel MSE ×1e3 %s (autoencoder floor %.2f); latent attitude error after alignment, "
        "mean %.1f°, median %.1f°; learned principal moments %s."
        % (checkpoint, ev["trajectories"], pixel_text(ev), ev["autoencoder_pixel_mse_x1e3"], enc["mean"],
           enc.get("median", float("nan")), moments_text(ev)),
    ]


def section(b):
    rep = load(os.path.join("models", "%s.report.json" % b))
    run = rep.get("run", "runs/%s-so3" % b)
    cfg = load(os.path.join(run, "config.json"))
    meta = load(os.path.join("data", b, "meta.json"))
    ev = load(os.path.join(run, "eval-test.json"))
    if cfg.get("chart") or (cfg.get("init_from") and cfg.get("schedule")):
        out = ["## %s\n" % b, dataset_line(b, meta, rep)] + recipe_training_lines(b, run, cfg, ev, rep.get("checkpoint", "last"))
        return "\n".join(out + [""] + quantisation_lines(b, rep))
    epochs = metrics(os.path.join(run, "metrics.jsonl"))
    best = [e for e in epochs if e.get("best")][-1]
    train_s = sum(e["train_seconds"] for e in epochs if e["epoch"] <= best["epoch"])
    windows = sum(e["windows_per_s"] * e["train_seconds"] for e in epochs if e["epoch"] <= best["epoch"])
    threads = sorted({e["threads"] for e in epochs})
    out = ["## %s\n" % b, dataset_line(b, meta, rep)]
    out.append("- Training: %d epoch(s), %s windows, %.1f minutes of training at %.0f windows/s, %s thread(s), "
               "batch %d, seed %d, on %s. The export uses `checkpoint_best.pt` (epoch %d, lowest validation "
               "L_dyn)." % (best["epoch"], format(int(round(windows)), ","), train_s / 60.0, windows / train_s,
                           "/".join(str(t) for t in threads), cfg["batch"], cfg["seed"], MACHINE, best["epoch"]))
    out.append("- Evaluation (`rbd-eval`, LibTorch, %d test trajectories): pixel MSE ×1e3 **%.2f ± %.2f** "
               "(autoencoder floor %.2f); latent attitude error after alignment %.0f°; learned principal "
               "moments %s."
               % (ev["trajectories"], ev["pixel_mse_x1e3"]["mean"], ev["pixel_mse_x1e3"]["std"],
                  ev["autoencoder_pixel_mse_x1e3"], ev["latent_attitude_error_deg"]["encoder"]["mean"],
                  moments_text(ev)))
    out.append("")
    return "\n".join(out + quantisation_lines(b, rep))


def quantisation_lines(b, rep):
    f = rep["files"]
    mse = rep["pixel_mse_x1e3"]
    lat = rep["int8_vs_f32_latent_attitude_deg"]
    out = []
    out.append("| quantisation report (`models/%s.report.json`, %d test trajectories) | value |"
               % (b, mse["trajectories"]))
    out.append("|---|---|")
    out.append("| files, float32 / int8 | %s B / %s B (%.1f %%) |"
               % (format(f["f32_bytes"], ","), format(f["int8_bytes"], ","), 100 * f["int8_over_f32"]))
    d = rep.get("libtorch_vs_runtime_f32")
    if d:
        out.append("| LibTorch vs runtime float32, max \\|R\\| entry / decoder output difference | %.1e / %.1e |"
                   % (d["max_abs_R_entry_difference"], d["max_abs_decoder_output_difference"]))
    cal = rep.get("calibration", {})
    search = cal.get("range_search", {})
    if search.get("method") == "output":
        enc, dec = search["encoder_capped_chordal_sq"], search["decoder_pixel_mse"]
        out.append("| calibration: %s frames, range search (encoder cost / decoder pixel MSE, before → after) "
                   "| %.2e → %.2e / %.2e → %.2e |" % (cal["frames"], enc["before"], enc["after"], dec["before"],
                                                       dec["after"]))
    bias = cal.get("bias_correction", {})
    if bias.get("method", "none") != "none":
        enc, dec = bias["encoder_capped_chordal_sq"], bias["decoder_pixel_mse"]
        kept = lambda e: "kept" if e["kept"] else "not kept"
        out.append("| bias correction (encoder cost / decoder pixel MSE, before → corrected) "
                   "| %.2e → %.2e, %s / %.2e → %.2e, %s |" % (enc["before"], enc["corrected"], kept(enc),
                                                            dec["before"], dec["corrected"], kept(dec)))
    if rep.get("requantised_from"):
        out.append("| int8 file made by | `rbd-requantize` from `%s` |" % rep["requantised_from"]["model"])
    out.append("| int8 vs float32 latent attitude, median / max | %.3f° / %.2f° (%d frames) |"
               % (lat["median"], lat["max"], lat["frames"]))
    out.append("| 30-step pixel MSE ×1e3, runtime float32 / int8 | %.2f / %.2f (ratio %.3f) |"
               % (mse["f32"]["mean"], mse["int8"]["mean"], mse["int8_over_f32"]))
    out.append("| arena bytes, float32 / int8 | %s / %s |"
               % (format(rep["arena_bytes"]["f32"], ","), format(rep["arena_bytes"]["int8"], ",")))
    out.append("")
    return out


def update_quantisation(bodies, path=os.path.join("models", "README.md")):
    """Rewrites only the quantisation table of the named bodies' sections
    from their reports (after rbd-requantize: the runs need not be here)."""
    with open(path) as f:
        text = f.read()
    for b in bodies:
        rep = load(os.path.join("models", "%s.report.json" % b))
        head = "| quantisation report (`models/%s.report.json`" % b
        start = text.index(head)
        end = text.find("\n\n", start)
        end = len(text) if end < 0 else end + 1
        text = text[:start] + "\n".join(quantisation_lines(b, rep)[:-1]) + "\n" + text[end:]
    with open(path, "w") as f:
        f.write(text)


def update(bodies, path=os.path.join("models", "README.md")):
    """Rewrites the header and the named bodies' sections of an existing
    README, keeping the other sections as they are (their runs need not be
    on this machine)."""
    with open(path) as f:
        parts = f.read().split("\n## ")
    kept = {p.split("\n", 1)[0].strip(): "## " + p.rstrip("\n") + "\n" for p in parts[1:]}
    out = [HEADER]
    for b in BODIES:
        out.append(section(b) if b in bodies else kept.get(b, "## %s\n\nnot available\n" % b))
    with open(path, "w") as f:
        f.write("\n".join(out))


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--body" and sys.argv[2] in BODIES:
        print(section(sys.argv[2]))
        return
    if len(sys.argv) >= 3 and sys.argv[1] == "--update" and all(b in BODIES for b in sys.argv[2:]):
        update(sys.argv[2:])
        return
    if len(sys.argv) >= 3 and sys.argv[1] == "--update-quantisation" and all(b in BODIES for b in sys.argv[2:]):
        update_quantisation(sys.argv[2:])
        return
    if len(sys.argv) != 1:
        sys.exit("usage: scripts/models-readme.py [--body B | --update B [B ...] | --update-quantisation B [B ...]], "
                 "B one of %s" % "|".join(BODIES))
    print(HEADER)
    for b in BODIES:
        try:
            print(section(b))
        except (OSError, KeyError, ValueError, IndexError) as e:
            print("## %s\n\nnot available: %s\n" % (b, e), file=sys.stdout)


HEADER = """# Shipped models

Twelve models, a float32 and an int8 file for each of the six bodies.
**Five bodies'** were trained without labels (`./rbd reproduce --body
NAME`, sections below): the prism, the cube, the non-uniform cube and
CloudSat by the chart recipe, the prism and the cube with two relabel
rounds after it and the non-uniform cube with one; the non-uniform prism
from the prism's first-round run (the two look alike), with two relabel
rounds. Each section gives its encoder's attitude error and its learned J
against the truth; docs/RESULTS.md ("The learned models") scores the int8
files in the flight runtime on fresh data. **CALIPSO's** was trained by
the paper's recipe on the CPU with a small budget (one epoch): it has
learned colour, position and coarse motion, not the attitude, and predicts
blurred images (the chart recipe does not learn it yet: docs/experiments.md,
E74a). Every int8 file is calibrated with the output-error range search
(docs/model-format.md); the four whose float32 file did not change since
were re-quantised from it with `rbd-requantize` (experiments.md, E83),
and the non-uniform prism's again with the bias correction (E88).
Every file is format version 2 and carries its encoder's attitude noise,
the attitude filter's measurement noise, calibrated without labels
(docs/model-format.md, "Attitude noise"; E91): made by
`rbd-requantize --rewrite-float` from each float32 file with the
calibration options of its int8 file, so the networks are the same bytes
as before (its report's `attitude_noise` gives the calibration).
docs/RESULTS.md compares them with the baselines.
Written by `scripts/models-readme.py` from the runs and the reports.

Every paper-recipe model is made by one command, `./rbd reproduce --body NAME --recipe paper`, which runs:

```
./rbd datagen --body NAME --out data/NAME                      # n 1000, steps 100, dt 1e-3, seed 0
./rbd train --data data/NAME --model so3 --out runs/NAME-so3 \\
            --epochs E --max-minutes 30 --batch 32 --threads T --seed 0
./rbd export --run runs/NAME-so3 --checkpoint best --out out/reproduce/NAME \\
             --calib-frames 512 --report-trajectories 50 --threads T
./rbd eval --run runs/NAME-so3 --split test --horizon 30
```

E is 2 for the prism and 1 for the other bodies; T defaults to 2 (`--threads`).
Pass `--threads 1` to use the shipped four runs' thread count. The shipped files were
exported with `--out models/NAME`. The paper-recipe models were
trained with 1 thread, two runs at a time. The four boxes' models are the
label-free recipes' instead, each made by one command too, as one run on its
own (the prism before J had a learning rate of its own, hence
`--lr-inertia 0`, the prism's default in `./rbd reproduce`; CloudSat beside one-thread experiments for its first 40
minutes):

```
./rbd reproduce --body prism --so3-only                  # the chart recipe: runs/prism-chart, runs/prism-so3-chart,
                                                         # then two relabel rounds: runs/prism-relabel{,2}, runs/prism-so3-relabel{,2}{-encoder,}
cp out/reproduce/prism-relabel2.{f32.rbdm,int8.rbdm,report.json} models/  # renamed to prism.*
./rbd reproduce --body cube --so3-only                   # the chart recipe with J's own rate 1e-3: runs/cube-chart, runs/cube-so3-chart,
                                                         # then the relabel round, J from the first round's: runs/cube-relabel, runs/cube-so3-relabel{-encoder,}
cp out/reproduce/cube-relabel.{f32.rbdm,int8.rbdm,report.json} models/    # renamed to cube.*
./rbd reproduce --body cube-nonuniform --so3-only        # the same: runs/cube-nonuniform-chart, runs/cube-nonuniform-so3-chart,
                                                         # runs/cube-nonuniform-relabel, runs/cube-nonuniform-so3-relabel{-encoder,}
cp out/reproduce/cube-nonuniform-relabel.{f32.rbdm,int8.rbdm,report.json} models/   # renamed to cube-nonuniform.*
./rbd reproduce --body cloudsat --so3-only --no-relabel  # the chart recipe, its chart on chroma blurred by 2 px: runs/cloudsat-chart, runs/cloudsat-so3-chart
cp out/reproduce/cloudsat-chart.{f32.rbdm,int8.rbdm,report.json} models/   # renamed to cloudsat.*
./rbd reproduce --body prism-nonuniform --so3-only       # from runs/prism-so3-chart: runs/prism-nonuniform-so3-from-prism,
                                                         # then the relabel round: runs/prism-nonuniform-relabel, runs/prism-nonuniform-so3-relabel{-encoder,}
cp out/reproduce/prism-nonuniform-relabel.{f32.rbdm,int8.rbdm,report.json} models/   # renamed to prism-nonuniform.*
```
The shipped prism's first relabel round (docs/experiments.md, E76) started
J at the seed's random J, before the recipe started it at the model
before's (`--init-inertia-from`, as its second round, E78, did), so that
command's first relabel round is not the shipped one bit for bit.
The recipe exports `checkpoint_best.pt` and `checkpoint_last.pt` and keeps
the one whose int8 file predicts the validation split's images better from
20 fitted frames (docs/training.md); the report's `checkpoint` says which.
Calibration of CALIPSO: min/max of every tensor
over 512 training frames, each range widened to include 0; of the five
learned models: the least expected quantisation error after each tensor's
activation (`mse`, now `rbd-export`'s default; docs/model-format.md).
The runtime's MSE differs slightly from `rbd-eval`'s: 50 trajectories, not
200, and the runtime decodes to bytes before scoring.

`./rbd inspect models/NAME.int8.rbdm` verifies and describes a file. The test
`shipped_models_verify` checks all twelve.
"""


if __name__ == "__main__":
    main()
