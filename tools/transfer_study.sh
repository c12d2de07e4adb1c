#!/usr/bin/env bash
# The transfer study end to end (README, "Transfer study"): collect demonstrations on `default` with each
# law, train the four policies, evaluate them on every shipped task, sweep the hole tilt for the geometric one.
# Usage: tools/transfer_study.sh [EPISODES] [TRIALS] [OUT] [MODE]     (defaults: 300 100 runs/study admittance)
#   MODE admittance: GAC / CAC on the velocity-servoed arm (8 ms); torque: the paper's GIC / CIC on the
#   torque-driven arm (2 ms)
set -euo pipefail
cd "$(dirname "$0")/.."
EPISODES=${1:-300}
TRIALS=${2:-100}
OUT=${3:-runs/study}
MODE=${4:-admittance}
GAC=.venv/bin/gac
case "$MODE" in
  admittance) GEO=gac; CART=cac; TASKS=default,case1,case2,case3,hw_case1,hw_case2 ;;
  torque)     GEO=gic; CART=cic; TASKS=default,case1,case2,case3 ;;
  *) echo "MODE: expected admittance or torque, got '$MODE'" >&2; exit 2 ;;
esac
mkdir -p "$OUT"
for LAW in $GEO $CART; do
  [ -d "$OUT/data_$LAW" ] || $GAC --log-level warning collect --task default --law $LAW --episodes "$EPISODES" --workers 2 \
      --out "$OUT/data_$LAW" --summary-json "$OUT/collect_$LAW.json"
done
for P in "$GEO gcev" "$CART cev" "$GEO cev" "$CART gcev"; do
  set -- $P
  $GAC --log-level warning train --data "$OUT/data_$1" --input "$2" --out "$OUT/${1}_$2.pt" --summary-json "$OUT/train_${1}_$2.json"
done
$GAC --log-level warning eval --policy "$OUT/${GEO}_gcev.pt" --policy "$OUT/${CART}_cev.pt" --policy "$OUT/${GEO}_cev.pt" \
    --policy "$OUT/${CART}_gcev.pt" --tasks "$TASKS" --trials "$TRIALS" --workers 2 \
    --plot "$OUT/eval.png" --summary-json "$OUT/eval.json" | tee "$OUT/eval.md"
$GAC --log-level warning eval --policy "$OUT/${GEO}_gcev.pt" --sweep x:-135:135:15 --trials $(( TRIALS / 5 > 2 ? TRIALS / 5 : 2 )) --workers 2 \
    --plot "$OUT/sweep_x.png" --summary-json "$OUT/sweep_x.json" | tee "$OUT/sweep_x.txt"
