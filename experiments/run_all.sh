#!/usr/bin/env bash
# Every figure of experiments/README.md, on apc2016-mit-binB, the demo generator's frames and the
# warehouse benchmark. Run from the repository root:
#   bash experiments/run_all.sh [binB|synthetic|benchmark|learned|all]
# (learned: the committed learned models of experiments/models/ against hand-tuned ones, how far
# learning can go on binB, how much of a learning run is chance, and whether learned parameters
# carry over to another scene)
# The benchmark is read from $WAREHOUSE (default: warehouse, made by `jaxseg benchmark -o warehouse`
# when missing).
set -euo pipefail
which="${1:-all}"
run() { echo "== $*"; /usr/bin/time -f "%e s wall" python "$@" ${QUIET:+-q}; }

if [[ "$which" == binB || "$which" == all ]]; then
  B=(--train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14)
  run experiments/fig4_objects.py "${B[@]}"
  run experiments/fig6_extra_candidates.py "${B[@]}" \
    --distractors apc2016-mit-pencilcup:0-7 --synthetic-distractors 20
  run experiments/fig7_crf.py "${B[@]}"
  run experiments/fig8_features.py "${B[@]}"
  run experiments/fig9a_labelling_selection.py "${B[@]}"
  run experiments/fig9b_postprocessing.py "${B[@]}"
  run experiments/fig10_forest.py "${B[@]}"
  run experiments/explain_features.py "${B[@]}"
fi
if [[ "$which" == synthetic || "$which" == all ]]; then
  S=(--train synthetic:0-23 --test synthetic:24-47)
  run experiments/fig4_objects.py "${S[@]}"
  run experiments/fig6_extra_candidates.py "${S[@]}" --synthetic-distractors 20
  run experiments/fig7_crf.py "${S[@]}"
  run experiments/fig8_features.py "${S[@]}"
  run experiments/fig9a_labelling_selection.py "${S[@]}"
  run experiments/fig9b_postprocessing.py "${S[@]}"
  run experiments/fig10_forest.py "${S[@]}"
  run experiments/explain_features.py "${S[@]}"
fi
if [[ "$which" == benchmark || "$which" == all ]]; then
  W="${WAREHOUSE:-warehouse}"
  [[ -e "$W/dataset.json" ]] || jaxseg benchmark -o "$W"
  F=(--train "$W:lab-train" --test "$W:lab-test" --test "$W:venue-test" --name benchmark)
  # the graph cuts (fig7, fig9a) on the first 25 frames of each split: every object appears
  Q=(--train "$W:lab-train:0-24" --test "$W:lab-test:0-24" --test "$W:venue-test:0-24" --name benchmark)
  run experiments/fig4_objects.py "${F[@]}"
  run experiments/fig6_extra_candidates.py "${F[@]}"
  run experiments/fig8_features.py "${F[@]}"
  run experiments/fig9b_postprocessing.py "${F[@]}"
  run experiments/fig10_forest.py "${F[@]}"
  run experiments/explain_features.py "${F[@]}"
  run experiments/fig9a_labelling_selection.py "${Q[@]}"
  run experiments/fig7_crf.py "${Q[@]}"
fi
if [[ "$which" == learned || "$which" == all ]]; then
  W="${WAREHOUSE:-warehouse}"
  [[ -e "$W/dataset.json" ]] || jaxseg benchmark -o "$W"
  M=experiments/models
  for data in binB pencilcup; do
    D=apc2016-mit-$data
    run experiments/compare_models.py --train "$D:0-7" --test "$D:8-14" --figure learned \
      --model "learned=$M/$data-learned.json" \
      --model "learned, colour sigmas frozen=$M/$data-learned-colour-frozen.json"
    run experiments/ablate_learned.py --test "$D:8-14" --name "$D" --model "$M/$data-learned.json"
    jaxseg -q info "$M/$data-learned.json" --force \
      --tables "experiments/results/$D/learned-tables.png" > /dev/null
  done
  run experiments/learning_ceiling.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14
  run experiments/learning_spread.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14
  run experiments/compare_models.py --train "$W:lab-train" --test "$W:lab-test" \
    --test "$W:venue-test" --name benchmark --figure learned \
    --model "learned=$M/benchmark-learned.json" \
    --model "learned, colour sigmas frozen=$M/benchmark-learned-colour-frozen.json"
  run experiments/ablate_learned.py --test "$W:lab-test" --test "$W:venue-test" --name benchmark \
    --model "$M/benchmark-learned.json"
  # each scene fitted with the parameters learned on the other two (the transfer figures)
  transfer() {  # the scene's model name, then compare_models' data arguments
    local own="$1" donor donors=()
    shift
    for donor in binB pencilcup benchmark; do
      [[ "$donor" == "$own" ]] && continue
      donors+=(--params-of "from $donor=$M/$donor-learned.json"
        --params-of "from $donor, colour frozen=$M/$donor-learned-colour-frozen.json")
    done
    run experiments/compare_models.py "$@" --figure transfer \
      --model "learned here=$M/$own-learned.json" "${donors[@]}"
  }
  transfer binB --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14
  transfer pencilcup --train apc2016-mit-pencilcup:0-7 --test apc2016-mit-pencilcup:8-14
  transfer benchmark --train "$W:lab-train" --test "$W:lab-test" --test "$W:venue-test" \
    --name benchmark
fi
