#!/usr/bin/env bash
# The Fetch GPU measurements (docs/tutorials/fetch.md, "On a GPU"), one stage per argument, each
# writing its JSON under $OUT as it finishes (a stage that outlasts the call leaves the others'):
#   bench-warp   experiments/bench_envs.py, whole env step and bare physics, reach/push/pick-and-place
#                at 1, 256, 4,096 and 16,384 envs on MuJoCo Warp        -> $OUT/bench_envs_warp.json
#   bench-jax    the same on MJX's JAX backend (each size compiles for minutes: SIZES to choose)
#                                                                         -> $OUT/bench_envs_jax.json
#   dynamics     experiments/fetch_dynamics.py on warp                   -> $OUT/dynamics_warp.json
#   validation   experiments/fetch_validation.py on warp (100 paired episodes each)
#                                                                         -> $OUT/validation_warp.json
# Needs the wheels of DEVELOPERS.md ("GPU runs") in .whl/, warp-lang and the full gymnasium-robotics
# (the validation's reference) among them.  Example: bash experiments/device_fetch.sh bench-warp dynamics
set -uo pipefail
cd "$(dirname "$0")/.."
run() { PYTHONUNBUFFERED=1 bash experiments/device_run.sh "$@"; }
names="fetch_reach fetch_push fetch_pick_and_place"
for stage in "$@"; do
  echo "== $stage ($(date +%T))"
  case "$stage" in
    bench-warp) run experiments/bench_envs.py --names $names --envs ${SIZES:-1 256 4096 16384} --steps 50 \
                  --set physics=mjx-warp --bare --out "$OUT/bench_envs_warp.json" ;;
    bench-jax) run experiments/bench_envs.py --names ${NAMES:-$names} --envs ${SIZES:-4096} --steps 50 --bare \
                  --out "$OUT/bench_envs_jax.json" ;;
    dynamics) run experiments/fetch_dynamics.py --physics mjx-warp --out "$OUT/dynamics_warp.json" ;;
    validation) run experiments/fetch_validation.py --physics mjx-warp --out "$OUT/validation_warp.json" ;;
    *) echo "unknown stage $stage" >&2; exit 2 ;;
  esac || echo "stage $stage failed: exit $?"
done
