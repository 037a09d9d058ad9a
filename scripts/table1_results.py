"""Table 1 with the learned models (docs/RESULTS.md): collecting each run's
figures into small committed files, and printing the tables from them.

`./rbd reproduce --table1` leaves, per body, in runs/table1/BODY/:
  so3-shipped/ or so3-seedS/     the so3 model (rbd-import of its float file):
      eval-{test,train}-o20.json         rbd-eval, float32, LibTorch
      score-int8-{test,train}-o{2,20}.json  rbd-score of its int8 file (flight runtime)
  MODEL-on-SOURCE-sK/            an lstm or node baseline on that encoder, seed K:
      eval-{test,train}-o20.json, learning_curve.jsonl, config.json
collect() writes one JSON per run to docs/results/table1/BODY/RUN.json: the
pixel MSE and attitude figures per split, the per-step curves of the test
split, and the training budget the run used. Python standard library only.
"""
import json
import math
import os

from result_files import BODIES, TITLES, load

OBSERVE = 20
# The paper's Table 1, test column, x1e3 (ours, LSTM, Neural ODE): its ratios
# are what ours are compared with (the renderers differ, the values do not compare).
PAPER_TEST = {
    "prism": (2.71, 3.47, 4.00),
    "cube": (3.97, 21.64, 9.43),
    "prism-nonuniform": (6.61, 4.52, 4.75),
    "cube-nonuniform": (4.85, 7.51, 7.94),
    "calipso": (0.87, 0.65, 0.71),
    "cloudsat": (0.65, 0.93, 0.66),
}


def _eval_figures(d):
    """The figures of an rbd-eval report (None if missing)."""
    if d is None:
        return None
    att = d.get("latent_attitude_error_deg") or {}
    pred = att.get("prediction_mean_per_step") or []
    return {
        "pixel_mse_x1e3": d["pixel_mse_x1e3"],
        "hold_last_seen_pixel_mse_x1e3": d.get("hold_last_seen_pixel_mse_x1e3"),
        "trajectories": d.get("trajectories"),
        "trajectories_refused": len(d.get("trajectories_refused") or []),
        "attitude_predicted_mean_deg": sum(pred) / len(pred) if pred else None,
        "attitude_predicted_last_deg": pred[-1] if pred else None,
        "encoder_median_deg": (att.get("encoder") or {}).get("median"),
        "per_step_pixel_mse_x1e3": d["per_step_pixel_mse_x1e3"]["mean"],
        "per_step_attitude_deg": pred,
    }


def _score_figures(d):
    """The figures of an rbd-score report (None if missing)."""
    if d is None:
        return None
    att = d["attitude_error_deg"]
    return {
        "pixel_mse_x1e3": d["pixel_mse_x1e3"],
        "hold_last_seen_pixel_mse_x1e3": d["hold_last_seen_pixel_mse_x1e3"]["mean"],
        "trajectories": d["trajectories"],
        "trajectories_refused": len(d.get("trajectories_refused") or []),
        "attitude_predicted_mean_deg": att["predicted_mean"],
        "attitude_predicted_last_deg": att["predicted_last_step_mean"],
        "encoder_median_deg": att["encoder_median"],
        "per_step_pixel_mse_x1e3": d["pixel_mse_x1e3_per_step"],
    }


def _budget(run_dir):
    """Training minutes and steps of a baseline run (its learning curve's last point)."""
    last = None
    try:
        with open(os.path.join(run_dir, "learning_curve.jsonl")) as f:
            for line in f:
                if line.strip():
                    last = json.loads(line)
    except OSError:
        return None
    config = load(os.path.join(run_dir, "config.json")) or {}
    b = config.get("baseline", {})
    return {"train_minutes": last.get("minutes") if last else None, "steps": last.get("steps") if last else None,
            "windows_per_step": b.get("batch"), "lr": b.get("lr"), "threads": 1, "seed": config.get("seed"),
            "source": os.path.basename(str(b.get("source_run", "")))}


def collect(body_dir, out_dir):
    """Writes out_dir/RUN.json for every finished run of body_dir; returns their names."""
    os.makedirs(out_dir, exist_ok=True)
    written = []
    for run in sorted(os.listdir(body_dir)):
        path = os.path.join(body_dir, run)
        if not os.path.isdir(path):
            continue
        ev = {s: _eval_figures(load(os.path.join(path, "eval-%s-o%d.json" % (s, OBSERVE)))) for s in ("test", "train")}
        if ev["test"] is None:
            continue  # not finished
        record = {"run": run, "observed_frames": OBSERVE, "horizon": 30, "libtorch": ev}
        long = _eval_figures(load(os.path.join(path, "long-o%d-h300.json" % OBSERVE)))
        if long is not None:
            record["long_horizon"] = dict(long, data="100 fresh trajectories (seed 4243), 300 predicted frames")
        if run.startswith("so3-"):
            record["model"] = "so3"
            record["runtime_int8"] = {
                "%s-o%d" % (s, n): _score_figures(load(os.path.join(path, "score-int8-%s-o%d.json" % (s, n))))
                for s in ("test", "train") for n in (2, OBSERVE)}
            config = load(os.path.join(path, "config.json")) or {}
            record["imported_from"] = {k: config.get("imported_from", {}).get(k) for k in ("run", "checkpoint", "bytes")}
        else:
            record["model"] = run.split("-on-")[0]
            record["budget"] = _budget(path)
        with open(os.path.join(out_dir, run + ".json"), "w") as f:
            json.dump(record, f, indent=1, sort_keys=True)
            f.write("\n")
        written.append(run)
    return written


def _mean_std(xs):
    m = sum(xs) / len(xs)
    return m, math.sqrt(sum((x - m) ** 2 for x in xs) / len(xs))


def _runs(results_dir, body):
    d = os.path.join(results_dir, body)
    if not os.path.isdir(d):
        return []
    return [load(os.path.join(d, f)) for f in sorted(os.listdir(d)) if f.endswith(".json")]


def _cell(values, bold=False):
    """'mean ± std over trajectories' of one run, or over runs: 'mean of means (spread s over n seeds)'."""
    if not values:
        return "n/a"
    if len(values) == 1:
        s = "%.2f ± %.2f" % (values[0]["mean"], values[0]["std"])
    else:
        m, spread = _mean_std([v["mean"] for v in values])
        s = "%.2f ± %.2f (seeds %d: ± %.2f)" % (m, sum(v["std"] for v in values) / len(values), len(values), spread)
    return "**%s**" % s if bold else s


def table1(results_dir):
    """Prints Table 1 (test and train), the attitude table, and the verdicts."""
    rows, verdicts = [], []
    print("| body | ours, int8, runtime, test | ours, float32, LibTorch, test | LSTM, test | Neural ODE, test | "
          "ours, int8, train | ours, float32, train | LSTM, train | Neural ODE, train | hold frame 19, test | "
          "ours / best baseline, test: int8, runtime | float32, LibTorch | paper: ours / best baseline |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for b in BODIES:
        runs = [r for r in _runs(results_dir, b) if r]
        if not runs:
            continue
        so3 = [r for r in runs if r["model"] == "so3"]
        base = {m: [r for r in runs if r["model"] == m] for m in ("lstm", "node")}
        ours_rt = {s: [r["runtime_int8"]["%s-o%d" % (s, OBSERVE)]["pixel_mse_x1e3"] for r in so3
                       if r["runtime_int8"].get("%s-o%d" % (s, OBSERVE))] for s in ("test", "train")}
        ours_lt = [r["libtorch"]["test"]["pixel_mse_x1e3"] for r in so3]
        ours_lt_train = [r["libtorch"]["train"]["pixel_mse_x1e3"] for r in so3 if r["libtorch"]["train"]]
        test = {m: [r["libtorch"]["test"]["pixel_mse_x1e3"] for r in base[m]] for m in base}
        train = {m: [r["libtorch"]["train"]["pixel_mse_x1e3"] for r in base[m] if r["libtorch"]["train"]] for m in base}
        means = {m: _mean_std([v["mean"] for v in test[m]]) for m in test if test[m]}
        ours = _mean_std([v["mean"] for v in ours_rt["test"]]) if ours_rt["test"] else None
        best = min(means, key=lambda m: means[m][0]) if means else None
        ratio, ratio_lt = "n/a", "n/a"
        if ours and best:
            ratio = "%.2f" % (ours[0] / means[best][0])
            ratio_lt = "%.2f" % (_mean_std([v["mean"] for v in ours_lt])[0] / means[best][0])
            gap = means[best][0] - ours[0]
            seeds = (len(ours_rt["test"]), len(test[best]))
            if min(seeds) > 1:
                spread = max(ours[1], means[best][1])
                against = "%s the seed-to-seed spread (%.2f)" % ("more than" if abs(gap) > spread else "within", spread)
            else:
                against = "seeds: %d of ours, %d of the %s, so no seed-to-seed spread of both" % (seeds[0], seeds[1], best)
                if max(seeds) > 1:
                    against += " (the %s's: %.2f)" % ("so3" if seeds[0] > 1 else best, ours[1] if seeds[0] > 1 else means[best][1])
            verdicts.append("%s: ours %s the better baseline (%s) by %.2f e-3 (%.2f x); %s" % (
                TITLES[b], "below" if gap > 0 else "above", best, abs(gap), ours[0] / means[best][0], against))
        hold = so3[0]["runtime_int8"]["test-o%d" % OBSERVE]["hold_last_seen_pixel_mse_x1e3"] if so3 and \
            so3[0]["runtime_int8"].get("test-o%d" % OBSERVE) else None
        lowest = min([("ours", ours[0])] + [(m, means[m][0]) for m in means], key=lambda t: t[1])[0] if ours else None
        paper = PAPER_TEST[b][0] / min(PAPER_TEST[b][1:])
        print("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %.2f |" % (
            TITLES[b], _cell(ours_rt["test"], lowest == "ours"), _cell(ours_lt), _cell(test["lstm"], lowest == "lstm"),
            _cell(test["node"], lowest == "node"), _cell(ours_rt["train"]), _cell(ours_lt_train), _cell(train["lstm"]),
            _cell(train["node"]), "%.2f" % hold if hold else "n/a", ratio, ratio_lt, paper))
        rows.append((b, so3, base))
    print()
    for v in verdicts:
        print("- " + v)
    print()
    print("| body | model | predicted attitude, mean over 30 steps | at step 30 | encoder median | runs |")
    print("|---|---|---|---|---|---|")
    for b, so3, base in rows:
        for name, runs, key in [("ours, int8, runtime", so3, "rt")] + [(m, base[m], "lt") for m in ("lstm", "node")]:
            figs = [r["runtime_int8"].get("test-o%d" % OBSERVE) if key == "rt" else r["libtorch"]["test"] for r in runs]
            figs = [f for f in figs if f]
            if not figs:
                continue
            mean = _mean_std([f["attitude_predicted_mean_deg"] for f in figs])
            last = _mean_std([f["attitude_predicted_last_deg"] for f in figs])
            print("| %s | %s | %.2f° | %.2f° | %.2f° | %d |" % (TITLES[b], name, mean[0], last[0],
                                                            figs[0]["encoder_median_deg"], len(figs)))


def long_horizon(results_dir):
    """Prints the long-horizon table: pixels and attitude over 100 and 300 predicted frames."""
    print("| body | model | pixel MSE x1e3, mean over 100 / at 100 | mean over 300 / at 300 | "
          "attitude, mean over 100 / at 100 | mean over 300 / at 300 |")
    print("|---|---|---|---|---|---|")
    for b in BODIES:
        for r in _runs(results_dir, b):
            h = r.get("long_horizon") if r else None
            if not h or len(h["per_step_pixel_mse_x1e3"]) < 300:
                continue
            px, att = h["per_step_pixel_mse_x1e3"], h["per_step_attitude_deg"]
            print("| %s | %s | %.2f / %.2f | %.2f / %.2f | %.1f° / %.1f° | %.1f° / %.1f° |" % (
                TITLES[b], r["run"], sum(px[:100]) / 100, px[99], sum(px) / len(px), px[299],
                sum(att[:100]) / 100, att[99], sum(att) / len(att), att[299]))
