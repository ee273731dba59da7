# AAC-JAX.  `make demo` and `make test` install what they need into .venv themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# Test workers: two processes, one per core of the CI machine; each test file stays on one worker
# (--dist loadfile), so its module fixtures compile once.  The real-time MAVLink flights fly beside
# them (they hold with every core busy: the flight under load), that flight alone after.
TEST_WORKERS ?= 2
NOT_LOADED := not every_core_busy
STAMP := $(VENV)/.installed
# Every install takes its versions from the lock (a pip constraints file of the whole tree, made by
# `make lock`); pyproject.toml keeps loose ranges for library users.
LOCK := requirements.lock
EXTRAS := dev,docs,tracking
export PYTHONUNBUFFERED := 1
# mkdocs-material's banner about its successor, printed on every build
export NO_MKDOCS_2_WARNING := 1

.PHONY: help install lock docs test test-fetch demo demo-record paper paper-msd paper-arm paper-quad td3-msd paper-smoke bench profile-gpu bench-cpu bench-envs fetch-cpu realtime-load short-runs fly-report beyond paper32-report pretrained compat clean

help:
	@echo "make demo       CPU-sized main job: mass-spring-damper, SAC+HER, no adviser vs PID2, 3 seeds"
	@echo "make test       lint and format check (ruff), then the CPU test suite"
	@echo "make test-fetch the MJX Fetch envs against Gymnasium-Robotics, and a CPU FetchReach training run"
	@echo "make demo-record run make demo and record its table and time (results/demo/) in the README"
	@echo "make paper      the paper's sweep on all three envs (experiments/paper.toml -> runs/paper; GPU-sized)"
	@echo "make paper-msd  / paper-arm / paper-quad: the paper's sweep on one env (runs/paper-<env>)"
	@echo "make td3-msd    the mass-spring-damper grid for SAC and TD3 on the same seeds (experiments/td3_msd.toml -> runs/td3_msd)"
	@echo "make paper-smoke the CPU-sized sweep of CI (experiments/smoke.toml -> runs/smoke)"
	@echo "make bench      ours vs Brax SAC, 1..1024 seeds, changes tried, matmul precision, the paper grid and"
	@echo "                the whole paper sweep cold and warm (results/bench_gpu.json; run it on a GPU)"
	@echo "make profile-gpu  a profiler trace of training chunks: kernels, time per kernel, busy (results/profile_gpu.json)"
	@echo "make bench-cpu  one-seed and 8-seed CPU throughput (writes results/bench_cpu.json)"
	@echo "make bench-envs env steps/s at 1,024 parallel envs, and the MJX Fetch envs at 1 and 1,024 (writes results/bench_envs.json)"
	@echo "make short-runs a short training run per env vs a random policy (results/short_runs.json)"
	@echo "make fly-report fly the committed quadcopter actor over MAVLink: 20 goals, one flight each per controller, against both vehicle loops (results/beyond/flights/like_for_like; in real time)"
	@echo "make beyond     advisers tuned and validated on saved weights, robustness, REPORT (results/beyond/)"
	@echo "make paper32-report the 32-seed sweeps on two seed sets (results/paper32, made on a GPU): side by side,"
	@echo "                the pre-registered stability test, gains chosen on set a and validated on set b's actors"
	@echo "make pretrained the authors' protocol on their pretrained Fetch and Hand actors, then the sound one"
	@echo "                (held-out tuning, trained and 5x horizons, steady state, intervals; results/pretrained)"
	@echo "make compat     SB3 SAC+HER policies on our adapter and on PointMaze, behind an adviser (results/compat/)"
	@echo "make install    create .venv and install aac-jax with its dev, docs and tracking extras, at the lock's versions"
	@echo "make lock       re-resolve the whole dependency tree into requirements.lock (pip-tools)"
	@echo "make docs       build the documentation site into site/ (mkdocs --strict)"

$(STAMP): pyproject.toml $(LOCK)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c $(LOCK) -e ".[$(EXTRAS)]"
	touch $(STAMP)

install: $(STAMP)

# pip-tools, not uv: it resolves with pip itself, so it reads pip's configured indexes and wheel
# folders (uv reads neither, and on a machine whose CPU-only torch is a local wheel it resolves
# PyPI's CUDA build, several GB); it runs in a venv of its own so the tool stays out of the tree
lock:
	test -x $(VENV)-lock/bin/python || $(PYTHON) -m venv $(VENV)-lock
	$(VENV)-lock/bin/python -m pip install --quiet --upgrade pip "pip-tools>=7.4"
	$(VENV)-lock/bin/pip-compile --quiet --extra dev --extra docs --extra tracking --strip-extras --allow-unsafe \
	  --no-emit-index-url --no-emit-find-links --output-file $(LOCK) pyproject.toml

docs: $(STAMP)
	$(VENV)/bin/mkdocs build --strict --site-dir site

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mkdocs build --strict --quiet --site-dir site
	@# the flights mostly wait on the wall clock: they fly beside the parallel pass (their log follows
	@# it), and the flight under load, whose busy processes would slow the pass, flies alone after
	log=$$(mktemp); $(VENV)/bin/pytest tests -m realtime -k "$(NOT_LOADED)" --durations=10 >$$log 2>&1 & flights=$$!; \
	$(VENV)/bin/pytest tests -n $(TEST_WORKERS) --dist loadfile -m "not realtime and not fetch" --durations=40; \
	passed=$$?; wait $$flights; flown=$$?; echo "== the realtime flights, beside the parallel pass"; cat $$log; \
	rm -f $$log; [ $$passed = 0 ] && [ $$flown = 0 ]
	$(VENV)/bin/pytest tests -m realtime -k "not ($(NOT_LOADED))" --durations=5

# the MJX Fetch envs against Gymnasium-Robotics, and a FetchReach training run: minutes of CPU each
test-fetch: $(STAMP)
	XLA_FLAGS="--xla_cpu_use_fusion_emitters=false $$XLA_FLAGS" $(VENV)/bin/pytest tests -m fetch --durations=10

demo: $(STAMP)
	$(VENV)/bin/aac-jax train --env mass_spring_damper --her future \
	  --train-adviser 1,0,0 --eval-adviser 1,0,0 --eval-adviser 1.3,0.1,0.1 \
	  --seeds 3 --out runs/demo --overwrite

demo-record: demo
	$(PY) experiments/demo_report.py --run runs/demo

paper: $(STAMP)
	$(VENV)/bin/aac-jax sweep experiments/paper --out runs/paper --overwrite

paper-msd: $(STAMP)
	$(VENV)/bin/aac-jax sweep experiments/paper_msd --out runs/paper-msd --overwrite

paper-arm: $(STAMP)
	$(VENV)/bin/aac-jax sweep experiments/paper_arm --out runs/paper-arm --overwrite

paper-quad: $(STAMP)
	$(VENV)/bin/aac-jax sweep experiments/paper_quad --out runs/paper-quad --overwrite

td3-msd: $(STAMP)
	$(VENV)/bin/aac-jax sweep experiments/td3_msd --out runs/td3_msd --overwrite

paper-smoke: $(STAMP)
	$(VENV)/bin/aac-jax sweep experiments/smoke --out runs/smoke --overwrite

bench: $(STAMP)
	$(PY) experiments/bench.py --changes --precision-seeds 256 1024 --precision-grid --cache-grid \
	  --sweep experiments/paper --out results/bench_gpu.json

profile-gpu: $(STAMP)
	$(PY) experiments/profile_gpu.py --out results/profile_gpu.json

bench-cpu: $(STAMP)
	$(PY) experiments/bench_cpu.py --out results/bench_cpu.json

bench-envs: $(STAMP)
	$(PY) experiments/bench_envs.py --names mass_spring_damper robot_arm quadcopter --envs 1024 --steps 100 --out results/bench_envs.json
	XLA_FLAGS="--xla_cpu_use_fusion_emitters=false $$XLA_FLAGS" $(PY) experiments/bench_envs.py \
		--names fetch_reach fetch_push fetch_pick_and_place --envs 1 1024 --steps 10 --merge --out results/bench_envs.json

# The CPU-sized Fetch sweeps (the Fetch results without a GPU), each copied into results/fetch/ without its
# checkpoints, then the Fetch results page results/fetch/FETCH.md.
FETCH_XLA := XLA_FLAGS="--xla_cpu_use_fusion_emitters=false $$XLA_FLAGS"
fetch-cpu: $(STAMP)
	set -e; for t in reach push; do \
	  $(FETCH_XLA) $(VENV)/bin/aac-jax sweep experiments/fetch_$${t}_cpu --out runs/fetch_$${t}_cpu --overwrite; \
	  rm -rf results/fetch/$${t}_cpu; mkdir -p results/fetch/$${t}_cpu/fetch_$$t; \
	  cp runs/fetch_$${t}_cpu/*.json runs/fetch_$${t}_cpu/*.md runs/fetch_$${t}_cpu/*.png results/fetch/$${t}_cpu/; \
	  cp runs/fetch_$${t}_cpu/fetch_$$t/config.json runs/fetch_$${t}_cpu/fetch_$$t/metrics.json \
	    runs/fetch_$${t}_cpu/fetch_$$t/timing.json results/fetch/$${t}_cpu/fetch_$$t/; \
	done
	$(PY) experiments/fetch_report.py

# The realtime pass under load, PASSES times, into results/deploy/realtime_under_load.json.
PASSES ?= 10
realtime-load: $(STAMP)
	$(PY) experiments/realtime_under_load.py --passes $(PASSES) --out results/deploy/realtime_under_load.json

short-runs: $(STAMP)
	$(PY) experiments/short_runs.py --out results/short_runs.json

# the committed actor (seed 4 of experiments/beyond/quad_longer) and its validated gains
RUN ?= results/beyond/sweeps/quad_longer/quadcopter
CELL ?= 3
ADVISER ?= 0.5,0.05,0.1
FLIGHTS ?= results/beyond/flights/like_for_like
fly-report: $(STAMP)
	$(PY) experiments/fly_report.py --run $(RUN) --cell $(CELL) --adviser $(ADVISER) --goals 20 --repeats 1 --jobs 3 \
	  --out $(FLIGHTS)

beyond: $(STAMP)
	$(PY) experiments/beyond_advisers.py
	$(PY) experiments/beyond_robustness.py
	$(PY) experiments/beyond_report.py

P32 := results/paper32
paper32-report: $(STAMP)
	$(PY) experiments/seed_sets_report.py --set a=$(P32)/paper32_a --set b=$(P32)/paper32_b \
	  --baseline results/beyond/sweeps/paper --out $(P32)
	PY=$(PY) bash experiments/score_registered.sh --sweep $(P32)/paper32_a --sweep $(P32)/paper32_b \
	  --out results/beyond/stability_prereg
	$(PY) experiments/beyond_advisers.py --runs $(P32)/paper32_a --validate-runs $(P32)/paper32_b \
	  --out results/beyond/held_out --readme ''
	$(PY) experiments/beyond_advisers.py --runs $(P32)/paper32_b --validate-runs $(P32)/paper32_a \
	  --out results/beyond/held_out_reverse --readme ''
	$(PY) experiments/beyond_report.py

pretrained: $(STAMP)
	$(PY) experiments/authors_protocol.py --episodes 50 --out results/pretrained
	$(PY) experiments/pretrained_sound.py --out results/pretrained

compat: $(STAMP)
	$(PY) -m pip install --quiet -c $(LOCK) -e ".[compat]"
	$(PY) experiments/compat_advised.py

clean:
	rm -rf runs/demo .pytest_cache site
