# flapmav: `make demo` and `make test` are all a fresh clone needs.
# Both create .venv/ at the repo root, install the locked dependencies into it
# (requirements/*.txt: every package at one version, with its hashes) and build the Rust
# extension into it (release mode). `make lock` refreshes the locks.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
UV     := $(VENV)/bin/uv
OUT    ?= results
# The locks: the demo's packages, and make test's (every extra), made by `make lock`
# from pyproject.toml and requirements/build.in. The demo's lock is drawn within the
# test lock, so the two agree on every package they share.
LOCK_DEMO := requirements/demo.txt
LOCK_TEST := requirements/test.txt
LOCK_UV   := requirements/uv.txt
# make lock refreshes every package to its newest release; LOCK_FLAGS= keeps today's
# pins and resolves only what pyproject.toml changed.
LOCK_FLAGS ?= --upgrade
LOCK_FOR   := --python-version 3.11 --python-platform x86_64-unknown-linux-gnu --generate-hashes --custom-compile-command "make lock" --quiet
# make test-latest: a second environment, without the lock and without Ray.
LATEST := .venv-latest
# uv checks certificates against the system's store (a proxy's CA lives there).
export UV_SYSTEM_CERTS := 1
# Reliability: the fuzzing campaigns' and the soak's time (s), and where their figures go.
FUZZ_S ?= 600
SOAK_S ?= 600
REL    := training/results/reliability
# make bench-core's base: the last commit before the thread pool's adaptive polling.
BASE   ?= 85f8726

.DEFAULT_GOAL := help
.PHONY: help system venv build build-all lock replay demo docs wheel results throughput bench-core bench-training scale trainers policies evaluation server fuzz soak test test-rust test-python test-latest lint clean

help:  ## List the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-12s %s\n", $$1, $$2}'

# The virtual environment, with the locked uv in it (the one package pip installs).
$(UV): $(LOCK_UV)
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --require-hashes -r $(LOCK_UV)
	touch $@

venv: $(UV)  ## Create the virtual environment

build: venv  ## Install the demo's locked dependencies and build the extension into .venv
	$(UV) pip install --quiet --python $(PY) -r $(LOCK_DEMO)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --release --quiet --uv

# The system packages the replays need: Debian's chromium (the browser test drives it
# headless) and libjs-three (three.js r111, which flapmav replay inlines). Installed with
# apt-get where this runs as root on Debian; elsewhere a note, and the browser test skips.
SYSTEM_PACKAGES := chromium libjs-three
THREE_JS := /usr/share/javascript/three/three.min.js

system:  ## Install the system packages of the replays (chromium, libjs-three) if missing, as root with apt-get
	@if command -v chromium >/dev/null 2>&1 && [ -f $(THREE_JS) ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing $(SYSTEM_PACKAGES) with apt-get"; \
	  (apt-get install -y --no-install-recommends $(SYSTEM_PACKAGES) || \
	   (apt-get update -qq && apt-get install -y --no-install-recommends $(SYSTEM_PACKAGES))) >/dev/null || \
	  echo "note: apt-get could not install $(SYSTEM_PACKAGES): the browser test will skip"; \
	else \
	  echo "note: chromium or libjs-three is missing and apt-get cannot run here (not root, or not Debian):"; \
	  echo "      flapmav replay needs libjs-three, and the browser test will skip without chromium"; \
	fi

build-all: venv system  ## The same with make test's lock: every extra (test, train with torch, scale with Ray, server), and the system packages
	$(UV) pip sync --quiet --python $(PY) $(LOCK_TEST)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --release --quiet --uv

lock: venv  ## Refresh the locks to today's newest releases (then rerun the results and commit both together)
	$(UV) pip compile pyproject.toml requirements/build.in --extra test --extra train --extra scale --extra server --extra jax --extra docs \
	  $(LOCK_FOR) $(LOCK_FLAGS) -o $(LOCK_TEST)
	$(UV) pip compile pyproject.toml requirements/build.in -c $(LOCK_TEST) $(LOCK_FOR) $(LOCK_FLAGS) -o $(LOCK_DEMO)
	echo uv | $(UV) pip compile - -c $(LOCK_TEST) $(LOCK_FOR) $(LOCK_FLAGS) -o $(LOCK_UV)

demo: build  ## Set up, print the hover trim, write the force sweep and fly the benchmark into $(OUT)/
	$(VENV)/bin/flapmav trim
	$(VENV)/bin/flapmav sweep --out $(OUT)/sweep
	$(VENV)/bin/flapmav bench --out $(OUT)/bench

docs: build-all  ## The documentation site, with warnings as errors, into docs/_build/html/ (index.html)
	$(PY) -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
	@echo "wrote docs/_build/html/index.html"

wheel: venv  ## An abi3 wheel of the package (CPython 3.10 and later; no Rust needed to install it) into dist/
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin build --release --quiet --out dist
	@ls dist/*.whl

results: build-all  ## Regenerate the committed results that the README shows, and its tables
	$(VENV)/bin/flapmav sweep --out training/results/sweep --quiet
	$(VENV)/bin/flapmav bench --out training/results/baselines --quiet
	$(VENV)/bin/flapmav sysid --out training/results/sysid > /dev/null
	$(PY) training/design_gains.py --from-sysid training/results/sysid/sysid_models.csv --compare training/results/sysid/lqr_comparison.md > /dev/null
	$(VENV)/bin/flapmav coupling --out training/results/coupling --quiet > /dev/null
	$(VENV)/bin/flapmav drift --out training/results/drift --quiet > /dev/null
	$(VENV)/bin/flapmav thesis --out training/results/thesis > /dev/null
	$(PY) training/update_readme.py

throughput: build-all  ## Measure throughput and profile PPO (a few minutes) into training/results/throughput; refresh the README
	$(VENV)/bin/flapmav bench-throughput --out training/results/throughput --ppo-config training/configs/hover.toml --quiet
	$(PY) training/update_readme.py

bench-core: build-all  ## The Rust core at BASE (default: the pool before its adaptive polling) against this tree's, taking turns, into training/results/throughput; refresh the README
	$(VENV)/bin/flapmav bench-core --base $(BASE) --ppo-config training/configs/hover.toml --out training/results/throughput --quiet
	$(PY) training/update_readme.py

bench-training: build-all  ## Time training to MIM's level: every learner of training/benchmarks/training.toml, each seed a process of its own (about 30 minutes on 2 cores) into training/results/training; refresh the README
	$(VENV)/bin/flapmav bench-training --cases training/benchmarks/training.toml --out training/results/training
	$(PY) training/update_readme.py

scale: build-all  ## RLlib's sampling (0, 1, 2 env runners) against SB3 on the hover config (a minute) into training/results/scale; refresh the README
	$(VENV)/bin/flapmav bench-scale --ppo-config training/configs/hover.toml --out training/results/scale
	$(PY) training/update_readme.py

trainers: build-all  ## SB3 against RLlib on the hover config (3 seeds each, about half an hour on 2 cores) with Ray Tune, scored on Hover; refresh the README
	$(PY) training/tune_sweep.py training/sweeps/trainers.toml --out training/policies/trainers \
	  --tasks Hover --results training/results/trainers --quiet
	$(PY) training/plot_learning.py training/policies/trainers --out training/results/trainers/learning_curves.png
	$(PY) training/update_readme.py

policies: build-all  ## Train the published study (25 groups x 5 seeds of PPO: generalists, residuals, specialists, and two on randomised vehicles; about 3.6 h on 2 cores, the sum of its groups' times in study.json) with Ray Tune into training/policies/study/
	$(PY) training/tune_sweep.py training/sweeps/study.toml --out training/policies/study --no-evaluate

evaluation: build-all  ## Score the study and the baselines (videos into $(OUT)/videos); the Pareto plot, the learning curves; the robustness study (model error, delays, noise); refresh the README
	$(VENV)/bin/flapmav evaluate --policy training/policies/study --out training/results/evaluation \
	  --video $(OUT)/videos --side-by-side Square --quiet
	cp $(OUT)/videos/square_ppo-mim-w2_vs_mim.gif training/results/evaluation/
	$(VENV)/bin/flapmav robustness --out training/results/robustness --quiet \
	  $(foreach g,mim_w2 regimes_mim_w8 regimes_mim_w8_randomized residual_mim_roll_w2_f0.1 residual_mim_roll_w2_f0.1_randomized residual_scfm_w8,--policy training/policies/study/$(g))
	$(PY) training/plot_learning.py training/policies/study --out training/results/evaluation/learning_curves.png
	$(PY) training/update_readme.py

# The README's replays: the generalist (PPO-MIM w2, seed 0) beside MIM on the square, every
# second cycle, committed with its screenshot; MIM's 25 s forward flight, its screenshot only.
REPLAY := training/results/replay
replay: build-all  ## The README's 3-D replays and their screenshots into training/results/replay (a minute)
	$(VENV)/bin/flapmav replay --policy training/policies/study/mim_w2/seed0 --controller mim --maneuver square --every 2 \
	  --out $(REPLAY)/square_ppo_vs_mim.html --screenshot $(REPLAY)/square_ppo_vs_mim.png --at 3.3
	$(VENV)/bin/flapmav replay --controller mim --maneuver forward --out $(OUT)/replay/forward_mim.html \
	  --screenshot $(REPLAY)/forward_mim.png --at 12 --follow

server: build-all  ## The server under load: 1 and 8 clients x 64 vehicles x 1,000 steps against stepping in process, and the Rust client (two minutes) into training/results/server; refresh the README
	FLAPMAV_PYTHON=$(abspath $(PY)) cargo build --release --locked --quiet --manifest-path rust/flapmav-client/Cargo.toml
	$(VENV)/bin/flapmav bench-server --out training/results/server --rust-client rust/flapmav-client/target/release/flapmav-client
	$(PY) training/update_readme.py

fuzz: build-all  ## Fuzz for FUZZ_S s (default 600): atheris on the Python entry points (70 %), the Rust harness (30 %), then the property tests' fuzz profile (a few minutes more); into training/results/reliability; refresh the README
	rm -f $(REL)/fuzz_rust.csv
	$(PY) -m tests.fuzz.campaign --seconds $$(( $(FUZZ_S) * 7 / 10 )) --out $(REL) --quiet
	FLAPMAV_FUZZ_S=$$(( $(FUZZ_S) * 3 / 10 / 6 )) FLAPMAV_FUZZ_CSV=$(abspath $(REL))/fuzz_rust.csv \
	  cargo test --release -p flapmav-core --test fuzz -- --nocapture --test-threads 1
	HYPOTHESIS_PROFILE=fuzz FLAPMAV_PROPERTY_CSV=$(REL)/property_examples.csv $(PY) -m pytest -q -p no:cacheprovider tests/property
	$(PY) -m tests.fuzz.summary --dir $(REL) > /dev/null
	$(PY) training/update_readme.py

soak: build-all  ## The soak (SOAK_S s, default 600: 1024 vehicles in the vector env, the SB3 adapter and the server) SB3 and RLlib runs killed and resumed, and a Tune sweep killed at every stage of a checkpoint (about 15 min); into training/results/reliability; refresh the README
	$(VENV)/bin/flapmav soak --out $(REL) --seconds $(SOAK_S) --quiet
	$(PY) training/kill_resume.py --out $(REL)
	$(PY) training/tune_kill_points.py --out $(REL) --quiet
	$(PY) training/update_readme.py

test: build-all test-rust test-python  ## Set up (make test's lock), then run cargo test and pytest (the server's Rust client included)

test-rust:
	cargo test --release

test-python:
	$(PY) -m pytest -q

# The newest releases, as a plain `pip install .[train,server]` gets them today (no lock, no
# Ray: Ray pins an older gymnasium), in $(LATEST)/; what was resolved is kept in
# $(LATEST)/requirements.txt. Ray's tests skip there; the published tables compare within
# their tolerance (tests/published.py).
test-latest: venv  ## Run pytest on the newest releases of every dependency (no lock, no Ray) in .venv-latest
	test -x $(LATEST)/bin/python || $(PYTHON) -m venv $(LATEST)
	$(UV) pip compile pyproject.toml requirements/build.in --extra test --extra train --extra server --extra jax --extra docs \
	  --upgrade --quiet --python $(LATEST)/bin/python -o $(LATEST)/requirements.txt
	$(UV) pip sync --quiet --python $(LATEST)/bin/python $(LATEST)/requirements.txt
	VIRTUAL_ENV=$(abspath $(LATEST)) $(LATEST)/bin/maturin develop --release --quiet --uv
	@echo "test-latest on: $$(grep -oE '^(numpy|gymnasium|torch|stable-baselines3|mypy)==[^ ]+' $(LATEST)/requirements.txt | tr '\n' ' ')"
	$(LATEST)/bin/python -m pytest -q

lint:  ## ruff (format and lint), clippy, rustfmt and the stub check (the server's Rust client too)
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .
	cargo clippy --workspace --all-targets -- -D warnings
	cargo fmt --check
	cargo clippy --locked --manifest-path rust/flapmav-client/Cargo.toml -- -D warnings
	cargo fmt --check --manifest-path rust/flapmav-client/Cargo.toml
	$(PY) -m mypy.stubtest flapmav_env._core

clean:  ## Remove build products and the virtual environment
	rm -rf target $(VENV) $(LATEST) $(OUT)
