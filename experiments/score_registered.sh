#!/usr/bin/env bash
# Score the second registration of the stability test with the code it pins: a worktree of the
# commit its [code] table names, aac_jax laid out from it as pip would (envs/ as aac_jax.envs),
# run by this checkout's Python. The scorer checks every pinned hash itself before scoring. The rule
# comes from this checkout (with its .sha256 beside it): it names the commit, so that commit
# cannot hold it.
#   PY=.venv/bin/python bash experiments/score_registered.sh --sweep results/paper32/paper32_a \
#       --sweep results/paper32/paper32_b --out results/beyond/stability_prereg
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
rule=experiments/stability_rule_v2.toml
commit=$(sed -n 's/^commit = "\(.*\)"$/\1/p' "$rule")
work=$(mktemp -d)
trap 'git worktree remove --force "$work/src" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add --quiet --detach "$work/src" "$commit"
mkdir "$work/pkg"
cp -r "$work/src/aac_jax" "$work/pkg/" && cp -r "$work/src/envs" "$work/pkg/aac_jax/envs"
echo "scoring with the code of $commit (the registration's)" >&2
PYTHONSAFEPATH=1 PYTHONPATH="$work/pkg" "$PY" "$work/src/experiments/stability_prereg.py" --rule "$rule" "$@"
