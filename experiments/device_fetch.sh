#!/usr/bin/env bash
# The Fetch GPU measurements (docs/tutorials/fetch.md, "On a GPU"), one stage per argument, each
# writing its JSON under $OUT as it finishes (a stage that outlasts the call leaves the others'):
#   dynamics-jax    experiments/fetch_dynamics.py on MJX's JAX backend, in the background
#                                                                   -> $OUT/dynamics_jax.json (.log)
#   validation-jax  experiments/fetch_validation.py on the JAX backend (100 paired episodes each,
#                   without the solver checks, which the CPU file holds), in the background
#                                                                   -> $OUT/validation_jax.json (.log)
#   bench-jax       experiments/bench_envs.py on the JAX backend, whole env step and bare physics,
#                   NAMES at SIZES (default push at 1, 256, 4,096 and 16,384), 20 steps; it compiles
#                   beside the background stages and times once they have ended
#                                                                   -> $OUT/bench_envs_jax.json
#   warp-install    joins the warp-lang parts of experiments/device_warp_parts.py that earlier calls
#                   copied to $HOME/parts, checks their digest and unpacks warp into .site/
#   bench-warp      bench_envs.py on MuJoCo Warp, whole env step and bare physics, reach, push and
#                   pick-and-place at SIZES (default 1, 256, 4,096 and 16,384), 50 steps
#                                                                   -> $OUT/bench_envs_warp.json
#   profile-warp    the parts of the env step, each traced, at 4,096 envs, each env (the bare physics
#                   too); push also with its substeps unrolled      -> $OUT/profile_warp.json
#   dynamics        fetch_dynamics.py on warp                      -> $OUT/dynamics_warp.json
#   validation      fetch_validation.py on warp (100 paired episodes each)
#                                                                   -> $OUT/validation_warp.json
# Needs the wheels of DEVELOPERS.md ("GPU runs") in .whl/. Example:
#   bash experiments/device_fetch.sh dynamics-jax bench-jax
set -uo pipefail
cd "$(dirname "$0")/.."
run() { PYTHONUNBUFFERED=1 bash experiments/device_run.sh "$@"; }
run -c "import sys" > /dev/null  # installs .site/ once, before any two runs start beside each other
names="fetch_reach fetch_push fetch_pick_and_place"
background=()
for stage in "$@"; do
  echo "== $stage ($(date +%T))"
  case "$stage" in
    dynamics-jax)
      run experiments/fetch_dynamics.py --physics mjx --out "$OUT/dynamics_jax.json" > "$OUT/dynamics_jax.log" 2>&1 &
      background+=($!) ;;
    validation-jax)
      run experiments/fetch_validation.py --physics mjx --no-solver-checks --out "$OUT/validation_jax.json" \
        > "$OUT/validation_jax.log" 2>&1 &
      background+=($!) ;;
    bench-jax) run experiments/bench_envs.py --names ${NAMES:-fetch_push} --envs ${SIZES:-1 256 4096 16384} --steps 20 \
                 --bare --compile-threads 12 ${background[@]:+--wait-for ${background[@]}} --out "$OUT/bench_envs_jax.json" ;;
    warp-install)
      cat $HOME/parts/warp.tar.xz.[0-9]* > /tmp/warp.tar.xz \
        && [ "$(sha256sum < /tmp/warp.tar.xz | cut -d' ' -f1)" = "$(cat $HOME/parts/warp.tar.xz.sha256)" ] \
        && python3 -c "import tarfile; tarfile.open('/tmp/warp.tar.xz', 'r:xz').extractall('.site', filter='data')" \
        && echo "warp unpacked into .site" ;;
    bench-warp) run experiments/bench_envs.py --names $names --envs ${SIZES:-1 256 4096 16384} --steps 50 \
                  --set physics=mjx-warp --bare --compile-threads 8 --out "$OUT/bench_envs_warp.json" ;;
    profile-warp)
      run experiments/bench_envs.py --names $names --envs 4096 --steps 50 --set physics=mjx-warp --bare --profile \
        --compile-threads 8 --out "$OUT/profile_warp.json" \
      && run experiments/bench_envs.py --names fetch_push --envs 4096 --steps 50 --set physics=mjx-warp \
        unroll_substeps=true --profile --compile-threads 8 --merge --out "$OUT/profile_warp.json" ;;
    dynamics) run experiments/fetch_dynamics.py --physics mjx-warp --out "$OUT/dynamics_warp.json" ;;
    validation) run experiments/fetch_validation.py --physics mjx-warp --out "$OUT/validation_warp.json" ;;
    *) echo "unknown stage $stage" >&2; exit 2 ;;
  esac || echo "stage $stage failed: exit $?"
done
for pid in "${background[@]}"; do wait "$pid" || echo "a background stage (pid $pid) failed: exit $?"; done
for log in "$OUT"/*_jax.log; do [ -f "$log" ] && { echo "== $log"; tail -n 4 "$log"; }; done
exit 0
