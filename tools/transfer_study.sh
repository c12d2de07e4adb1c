#!/usr/bin/env bash
# The transfer study end to end (README, "Transfer study"): collect demonstrations on `default` with each
# law, train the four policies, evaluate them on every shipped task, sweep the hole tilt for GAC+GCEV.
# Usage: tools/transfer_study.sh [EPISODES] [TRIALS] [OUT]     (defaults: 300 100 runs/study)
set -euo pipefail
cd "$(dirname "$0")/.."
EPISODES=${1:-300}
TRIALS=${2:-100}
OUT=${3:-runs/study}
GAC=.venv/bin/gac
mkdir -p "$OUT"
for LAW in gac cac; do
  [ -d "$OUT/data_$LAW" ] || $GAC --log-level warning collect --task default --law $LAW --episodes "$EPISODES" --workers 2 \
      --out "$OUT/data_$LAW" --summary-json "$OUT/collect_$LAW.json"
done
$GAC --log-level warning train --data "$OUT/data_gac" --input gcev --out "$OUT/gac_gcev.pt" --summary-json "$OUT/train_gac_gcev.json"
$GAC --log-level warning train --data "$OUT/data_cac" --input cev  --out "$OUT/cac_cev.pt"  --summary-json "$OUT/train_cac_cev.json"
$GAC --log-level warning train --data "$OUT/data_gac" --input cev  --out "$OUT/gac_cev.pt"  --summary-json "$OUT/train_gac_cev.json"
$GAC --log-level warning train --data "$OUT/data_cac" --input gcev --out "$OUT/cac_gcev.pt" --summary-json "$OUT/train_cac_gcev.json"
$GAC --log-level warning eval --policy "$OUT/gac_gcev.pt" --policy "$OUT/cac_cev.pt" --policy "$OUT/gac_cev.pt" --policy "$OUT/cac_gcev.pt" \
    --tasks default,case1,case2,case3,hw_case1,hw_case2 --trials "$TRIALS" --workers 2 \
    --plot "$OUT/eval.png" --summary-json "$OUT/eval.json" | tee "$OUT/eval.md"
$GAC --log-level warning eval --policy "$OUT/gac_gcev.pt" --sweep x:-135:135:15 --trials $(( TRIALS / 5 > 2 ? TRIALS / 5 : 2 )) --workers 2 \
    --plot "$OUT/sweep_x.png" --summary-json "$OUT/sweep_x.json" | tee "$OUT/sweep_x.txt"
