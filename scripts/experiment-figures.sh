#!/usr/bin/env bash
# Redraws the figures of docs/experiments.md from the learning curves kept in
# docs/experiments/curves/ (copies of the runs' learning_curve.jsonl).
#
#   scripts/experiment-figures.sh            draw into docs/img/experiments/
#   scripts/experiment-figures.sh --collect  first copy runs/prism-*/learning_curve.jsonl there
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CURVES="$ROOT/docs/experiments/curves"
OUT="$ROOT/docs/img/experiments"
PLOT="$ROOT/build/${RBD_PRESET:-host-release}/bin/rbd-plot"

case "${1:-}" in
  --collect)
    mkdir -p "$CURVES"
    for run in "$ROOT"/runs/prism-*/; do
      [ -f "$run/learning_curve.jsonl" ] && cp "$run/learning_curve.jsonl" "$CURVES/$(basename "$run").jsonl"
    done
    ;;
  "") ;;
  -h|--help) sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "experiment-figures: unknown option '$1' (try --help)" >&2; exit 2 ;;
esac
[ -x "$PLOT" ] || { echo "experiment-figures: $PLOT missing (./rbd build first)" >&2; exit 1; }
mkdir -p "$OUT"

curve() { echo "$1=$CURVES/prism-$2.jsonl"; }
# attitude_figure FILE TITLE CURVE...: the median aligned attitude error by windows seen.
attitude_figure() {
  local file="$1" title="$2"
  shift 2
  "$PLOT" --curves --metric att_enc_median_deg --x windows_seen --y-label "deg" --title "$title" --out "$OUT/$file" "$@"
}
main=("$(curve ceiling-encoder ceiling-encoder)" "$(curve control control)" "$(curve E1-rotate e1-rotate)"
      "$(curve E2-encoder-first e2-encoder-first)" "$(curve E3-priors-only e3-rotate-only)"
      "$(curve E4-seq3 e4-short-windows)" "$(curve E5-seq20 e5-long-windows)")
seeds=("$(curve E2-seed0 e2-encoder-first)" "$(curve E6-seed1 e6-encoder-only-seed1)"
       "$(curve E6-seed2 e6-encoder-only-seed2)")

"$PLOT" --curves --metric att_enc_median_deg --x windows_seen --y-label "deg" \
  --title "prism: aligned encoder attitude error, median (32 validation trajectories)" \
  --out "$OUT/attitude-median.png" "${main[@]}"
"$PLOT" --curves --metric att_enc_traj_median_deg --x windows_seen --y-label "deg" \
  --title "prism: encoder attitude error, alignment per trajectory, median" \
  --out "$OUT/attitude-per-trajectory.png" "${main[@]}"
"$PLOT" --curves --metric att_enc_median_deg --x windows_seen --y-label "deg" \
  --title "prism: E2's first stage, three seeds (split and initial weights differ)" \
  --out "$OUT/attitude-seeds.png" "${seeds[@]}"
"$PLOT" --curves --metric J_m0,J_m1 --x windows_seen --y-label "normalised moment (truth 0.25, 0.85)" \
  --title "prism control: the learned J's normalised principal moments" \
  --out "$OUT/control-J.png" "$CURVES/prism-control.jsonl"
"$PLOT" --curves --metric ae_mse_x1e3,pred_mse_x1e3,decoder_ceiling_mse_x1e3 --x windows_seen --y-label "pixel MSE x1e3" \
  --title "prism: decoder ceiling (decode of the true attitude)" \
  --out "$OUT/decoder-ceiling.png" "$CURVES/prism-ceiling-decoder.jsonl" 2>/dev/null ||
  "$PLOT" --curves --metric decoder_ceiling_mse_x1e3 --x windows_seen --y-label "pixel MSE x1e3" \
    --title "prism: decoder ceiling (decode of the true attitude)" \
    --out "$OUT/decoder-ceiling.png" "ceiling=$CURVES/prism-ceiling-decoder.jsonl"
# The second round (E7-E13): against training minutes, because E9 and E10 train
# on 40-frame windows (four times the frames per window).
second=("$(curve E7-encoder-only-long e7-encoder-long)" "$(curve E8-consensus e8-consensus)"
        "$(curve E9-conservation e9-conservation)" "$(curve E10-conservation-only e10-conservation-only)"
        "$(curve E11-true-J e11-true-inertia)" "$(curve E12-lr-drop e12-lr-drop)" "$(curve E13-fit e13-fit)")
"$PLOT" --curves --metric att_enc_median_deg --y-label "deg" \
  --title "prism: median attitude error, second round" \
  --out "$OUT/attitude-median-round2.png" "${second[@]}"
"$PLOT" --curves --metric J_m0 --y-label "smallest normalised moment (truth 0.25)" \
  --title "prism: the learned J's smallest normalised moment (E9, E10 run to a degenerate J)" \
  --out "$OUT/J-round2.png" "${second[@]}"
# From the ceiling (E15-E19): the same supervised start, then self-supervised terms.
ceiling=("$(curve E15-E2-stage0 e15-from-ceiling)" "$(curve E16-latent e16-from-ceiling-latent)"
         "$(curve E17-rotate e17-from-ceiling-rotate)" "$(curve E18-latent-true-J e18-from-ceiling-true-inertia)"
         "$(curve E19-fit-true-J e19-fit-from-ceiling-true-inertia)")
attitude_figure attitude-from-ceiling.png "prism: from a supervised encoder (6-8 deg) to self-supervised terms" "${ceiling[@]}"
"$PLOT" --curves --metric pred_mse_x1e3 --x windows_seen --y-label "pixel MSE x1e3" \
  --title "prism: 30-step predicted-frame pixel MSE (hold frame 1: 71.8)" \
  --out "$OUT/pred-mse.png" "$(curve control control)" "$(curve E2-encoder-first e2-encoder-first)"
# The third round: from the ceiling with a fresh optimiser (E20-E25), by stride.
screen=("$(curve E20-stride1 e20-from-ceiling-stride1)" "$(curve E21-stride4 e21-from-ceiling-stride4)"
        "$(curve E22-stride8 e22-from-ceiling-stride8)" "$(curve E23-stride12 e23-from-ceiling-stride12)"
        "$(curve E24-fit e24-from-ceiling-fit)" "$(curve E25-fit-stride4 e25-from-ceiling-fit-stride4)")
attitude_figure attitude-from-ceiling-stride.png "prism: from a supervised encoder, by frame stride" "${screen[@]}"
# From scratch at stride 12 (E26-E30).
scratch=("$(curve E26-stride12 e26-stride12)" "$(curve E27-rotate e27-stride12-rotate)"
         "$(curve E28-ae-dyn e28-stride12-ae-dyn)" "$(curve E29-spread10 e29-stride12-spread10)"
         "$(curve E30-spread3 e30-stride12-spread3)")
attitude_figure attitude-stride12.png "prism: from scratch at frame stride 12" "${scratch[@]}"
# The basins (E31-E39): supervised starts of 8.5, 22, 37 and 48 degrees at stride 12.
basin=("$(curve E31-latent-from-37 e31-start37-latent)" "$(curve E32-latent-from-22 e32-start22-latent)"
       "$(curve E35-fit-from-37 e35-start37-fit)" "$(curve E36-fit-from-8.5 e36-from-ceiling-fit)"
       "$(curve E37-fit-from-48 e37-start48-fit)" "$(curve E39-robust-fit-from-48 e39-start48-fit-robust)")
attitude_figure attitude-basin.png "prism: stride 12 from supervised starts, latent terms and fit" "${basin[@]}"
# The fourth round (E41-E47; E48 is in the table only): the fit at stride 12 by learning rate and start.
lr=("$(curve E41a-starts-lr1e-3-from-47 e41a-start47-fit-starts)" "$(curve E41b-starts-norm-lr1e-3-from-47 e41b-start47-fit-starts-norm)"
    "$(curve E44-lr2e-4-from-47 e44-start47-fit-lr2e-4)" "$(curve E41c-starts-norm-lr2e-4-from-47 e41c-start47-fit-starts-norm-lr2e-4)"
    "$(curve E42-as-E41c-from-66 e42-start66-fit-starts-norm-lr2e-4)" "$(curve E43b-as-E41c-from-E2-stage0 e43b-from-e2stage0-fit-lr2e-4)"
    "$(curve E47-J-first-from-E2-stage0 e47-from-e2stage0-J-first)" "$(curve E45-as-E41c-from-scratch e45-scratch-fit-lr2e-4)")
attitude_figure attitude-basin-lr.png "prism: the fit at stride 12 by learning rate and start" "${lr[@]}"
# The fifth round (E54-E58): from the label-free chart, against the fourth round's best.
chart=("$(curve E58-rbd-chart-ranks-then-fit e58-rbd-chart-ranks-then-fit)" "$(curve E57-rbd-chart-test-only-then-fit e57-rbd-chart-then-fit)" "$(curve E56-fit-from-chart e56-fit-from-chart)"
       "$(curve E41c-fit-from-supervised-47 e41c-start47-fit-starts-norm-lr2e-4)"
       "$(curve E54-scratch-fit-rotate-ae e54-scratch-fit-rotate-ae)" "$(curve E45-scratch-fit e45-scratch-fit-lr2e-4)")
attitude_figure attitude-chart.png "prism: the fit from the label-free chart (E56-E58) and from scratch" "${chart[@]}"
# The sixth round (E59-E62): the recipe on the prism and the non-uniform cube.
round6=("$(curve E59-temporal-chart-then-fit e59-chart-temporal-fit-lr-drop)" "$(curve E58-rank-sum-chart-then-fit e58-rbd-chart-ranks-then-fit)"
        "E60-cube-nonuniform=$CURVES/cube-nonuniform-e60-chart-recipe.jsonl")
attitude_figure attitude-recipe.png "the label-free recipe: prism (E58, E59) and non-uniform cube (E60)" "${round6[@]}"
# The seventh round (E65): the recipe as one command, its decoder beside the fit at 1e-3.
round7=("$(curve E65-reproduce-chart e65-reproduce-chart)" "$(curve E59-temporal-chart-then-fit e59-chart-temporal-fit-lr-drop)")
attitude_figure attitude-reproduce.png "prism: ./rbd reproduce --recipe chart (E65) against E59" "${round7[@]}"
"$PLOT" --curves --metric ae_mse_x1e3 --x windows_seen --y-label "x1e-3" \
  --title "prism: reconstruction with the decoder at its own rate from the start (E65) and after E59 (E61, E62)" \
  --out "$OUT/reconstruction-reproduce.png" "$(curve E65-reproduce-chart e65-reproduce-chart)" \
  "$(curve E61-decoder-at-5e-5 e61-decoder-beside-fit-lr5e-5)" "$(curve E62-decoder-at-1e-3 e62-decoder-own-rate)"
# The fitted-state prediction and the two-frame one, with the decoder beside the fit (E61, E62).
"$PLOT" --curves --metric att_pred_fit_mean_deg --x windows_seen --y-label "deg" \
  --title "prism: predicted attitude from the state fitted to 20 frames (E61, E62)" \
  --out "$OUT/attitude-predicted-fit.png" "$(curve E61-decoder-at-5e-5 e61-decoder-beside-fit-lr5e-5)" \
  "$(curve E62-decoder-at-1e-3 e62-decoder-own-rate)"
# The ninth round (E67, E68): the cube with J at the stages' rate and at its own.
cube_j=("E67-J-at-stage-rate=$CURVES/cube-e67-chart-recipe-22min.jsonl" "E68-J-at-1e-3=$CURVES/cube-e68-lr-inertia.jsonl")
"$PLOT" --curves --metric J_m0 --x windows_seen --y-label "smallest normalised moment (truth 1)" \
  --title "cube: J's smallest moment, E67 (stage rate), E68 (1e-3)" \
  --out "$OUT/cube-J-rate.png" "${cube_j[@]}"
"$PLOT" --curves --metric att_pred_fit_mean_deg --x windows_seen --y-label "deg" \
  --title "cube: predicted from 20 frames, E67, E68" \
  --out "$OUT/cube-predicted-fit.png" "${cube_j[@]}"
# The fifteenth round (E86): the baselines on the shipped prism's encoder, from 20 frames, against its J run.
# E86d is E86a (60 minutes) continued to 120: the first hour of its curve is E86a's.
baselines=("$(curve E78b-ours-J-run e78b-relabel2-inertia)" "$(curve E86a-d-LSTM e86d-lstm-on-so3-encoder-120min)"
           "$(curve E86c-neural-ODE-lr2e-4 e86c-node-on-so3-encoder-lr2e-4)" "$(curve E86b-neural-ODE-lr1e-3 e86b-node-on-so3-encoder-lr1e-3)")
"$PLOT" --curves --metric pred_fit_mse_x1e3 --x minutes --y-label "pixel MSE x1e-3, 30 frames after 20 seen" --log-y \
  --title "prism, 20 frames seen: ours (J run) and baselines on its encoder" \
  --out "$OUT/prism-baselines-20-frames.png" "${baselines[@]}"
