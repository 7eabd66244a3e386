# bellkit: `make demo` runs the main job (bellkit tour), `make test` runs lint, types, the docs build
# and the test suite.
# Each target creates the virtual environment it needs (.venv) on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test lock smoke-latest test-portable lint typecheck docs notebooks serve-docs browser-deps pytest bench bench-planning-scale bench-tabular bench-interop bench-bandits bench-dqn bench-dqn-tricks bench-ope bench-sweep bench-exploration bench-responsiveness bench-notebooks clean

# The environment is installed from the lock (requirements/*.lock: exact versions with hashes), never
# resolved at install time: pip installs uv from bootstrap.lock, uv installs dev.lock, then bellkit
# itself, editable and without build isolation (setuptools and wheel are in the lock too).
# `make lock` refreshes the locks on purpose (docs/development.md).
LOCKS  := requirements/bootstrap.lock requirements/dev.lock requirements/core.lock
UV     := $(BIN)/uv
$(STAMP): pyproject.toml $(LOCKS)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --only-binary :all: \
		--require-hashes -r requirements/bootstrap.lock
	$(UV) pip sync --quiet --python $(BIN)/python --require-hashes requirements/dev.lock
	$(UV) pip install --quiet --python $(BIN)/python --no-deps --no-build-isolation -e .
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/bellkit tour

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP)
	$(BIN)/pytest -n 2 --dist loadgroup --durations=15

# The documentation site (mkdocs + Material + mkdocstrings), built with --strict: a warning fails it.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

serve-docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs serve --dev-addr 127.0.0.1:8000

# The browser test needs Debian's chromium and chromium-driver; install them when missing (as root,
# with apt-get). Where that is impossible the browser test is skipped and says why.
browser-deps:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
		apt-get install -y -q chromium chromium-driver >/dev/null 2>&1 || \
		{ apt-get update -q >/dev/null && apt-get install -y -q chromium chromium-driver >/dev/null; } || \
		echo "browser-deps: could not install chromium; the browser test will be skipped"; \
	else echo "browser-deps: chromium missing and no root apt-get; the browser test will be skipped"; fi

# The tests that compare two code paths bit for bit, computed as another CPU would: XLA limited to
# SSE4.2 (no AVX) and numba compiled for a generic x86-64. No test pins float bits; these check that
# "the same numbers" holds whatever instructions the machine has. The XLA cache is off so nothing
# compiled for this CPU's full instruction set is reused.
PORTABLE_XLA    := tests/deep/test_agent.py tests/deep/test_compiled.py
PORTABLE_XLA_K  := lean_loop or test_resume_equals_uninterrupted or same_seed or do_not_depend_on_the_batch
PORTABLE_NUMBA  := tests/tabular/test_backends.py
test-portable: $(STAMP)
	XLA_FLAGS=--xla_cpu_max_isa=SSE4_2 BELLKIT_XLA_CACHE=off \
		$(BIN)/pytest -q -n 2 -p no:cacheprovider $(PORTABLE_XLA) -k "$(PORTABLE_XLA_K)"
	NUMBA_CPU_NAME=generic NUMBA_CACHE_DIR=$(CURDIR)/.numba-generic \
		$(BIN)/pytest -q -n 2 -p no:cacheprovider $(PORTABLE_NUMBA)

# The notebooks (examples/notebooks) run with their small budgets in the docs build and the tests;
# each runs once per make test (see examples/notebooks/execute.py).
test: export BELLKIT_QUICK := 1
test: lint typecheck docs browser-deps pytest test-portable

# The lecture's notebooks at their full budgets, into docs/notebooks/ (what `make docs` then renders).
notebooks: $(STAMP)
	BELLKIT_QUICK=0 $(BIN)/python examples/notebooks/execute.py

# Refresh the locks to today's releases, on purpose: the change lands in its own commit with
# `make test` passing on it. dev.lock is what make demo and make test install; core.lock (the core
# dependencies alone, at dev.lock's versions) is what the plain-install tests install; bootstrap.lock
# is uv itself. --universal: one lock for Linux, macOS and Windows, every Python bellkit supports.
LOCK_FLAGS := --universal --python-version 3.11 --generate-hashes --quiet --custom-compile-command "make lock"
lock: $(STAMP)
	$(UV) pip compile pyproject.toml requirements/tools.in --extra dev --extra view --upgrade $(LOCK_FLAGS) \
		-o requirements/dev.lock
	$(UV) pip compile pyproject.toml -c requirements/dev.lock $(LOCK_FLAGS) -o requirements/core.lock
	$(UV) pip compile requirements/bootstrap.in -c requirements/dev.lock $(LOCK_FLAGS) \
		-o requirements/bootstrap.lock

# Outside the lock: a plain `pip install .` into a new venv, resolved today, within pyproject.toml's
# ranges (what a user who installs bellkit into their own environment gets). It imports bellkit and
# solves the lecture's robot on a line; not part of make test, which must not resolve anything.
smoke-latest: $(STAMP)
	rm -rf .smoke-venv
	$(UV) venv --quiet --python $(PYTHON) .smoke-venv
	$(UV) pip install --quiet --python .smoke-venv/bin/python .
	cd /tmp && $(CURDIR)/.smoke-venv/bin/python $(CURDIR)/tests/install/smoke.py
	rm -rf .smoke-venv

# Benchmarks install their peers (pymdptoolbox, ...) into their own environment, .bench-venv.
BENCH := .bench-venv
$(BENCH)/.installed: pyproject.toml
	$(PYTHON) -m venv $(BENCH)
	$(BENCH)/bin/python -m pip install --quiet --upgrade pip
	$(BENCH)/bin/python -m pip install --quiet -e ".[datasets,ray]" pymdptoolbox mdpsolver quantecon mabwiser contextualbandits SMPyBandits
	@touch $@

bench: $(BENCH)/.installed
	$(BENCH)/bin/python benchmarks/planning.py --json benchmarks/results/planning.json

# Planning at scale: the slow grid against mdpsolver and QuantEcon, mdpsolver's own protocol,
# 10^7 states in one process, and value iteration on a local Ray cluster (benchmarks/planning_scale.py).
bench-planning-scale: $(BENCH)/.installed
	for suite in grid mdpsolver big ray; do \
		$(BENCH)/bin/python benchmarks/planning.py --suite $$suite --json benchmarks/results/planning-$$suite.json \
			| tee benchmarks/results/planning-$$suite.txt; \
	done

# Not a timing: every input form of FiniteMDP.from_pymdptoolbox against pymdptoolbox's own PolicyIteration.
bench-interop: $(BENCH)/.installed
	$(BENCH)/bin/python benchmarks/interop_pymdptoolbox.py
	$(BENCH)/bin/python benchmarks/interop_quantecon.py

bench-bandits: $(BENCH)/.installed
	$(BENCH)/bin/python benchmarks/bandits.py --json benchmarks/results/bandits.json

bench-tabular: $(STAMP)
	$(BIN)/python benchmarks/tabular.py --json benchmarks/results/tabular.json

# DQN: Stable-Baselines3 with torch 2.13 (CPU build) in its own environment.
DEEP_BENCH := .bench-deep-venv
$(DEEP_BENCH)/.installed: pyproject.toml
	$(PYTHON) -m venv $(DEEP_BENCH)
	$(DEEP_BENCH)/bin/python -m pip install --quiet --upgrade pip
	$(DEEP_BENCH)/bin/python -m pip install --quiet torch==2.13.0
	$(DEEP_BENCH)/bin/python -m pip install --quiet -e ".[deep]" stable-baselines3 flax tyro tensorboard
	@touch $@

bench-dqn: $(DEEP_BENCH)/.installed
	$(DEEP_BENCH)/bin/python benchmarks/dqn.py --json benchmarks/results/dqn.json

# DQN's tricks (issue 25): CleanRL's classic-control table, DeepSea, and speed against c51_jax.py
# (CLEANRL=<a clone of vwxyzjn/cleanrl> adds the peer).
bench-dqn-tricks: $(DEEP_BENCH)/.installed
	$(DEEP_BENCH)/bin/python benchmarks/dqn_tricks.py --json benchmarks/results/dqn-tricks.jsonl \
		--plot docs/img/deepsea.png $(if $(CLEANRL),--cleanrl $(CLEANRL))

# Off-policy evaluation (issue 26): OBP 0.5.7 declares Python < 3.11 and torch 1.12, yet imports and
# runs on 3.11 with the deep venv's torch; it goes in there, never into bellkit's dependencies.
$(DEEP_BENCH)/.obp: $(DEEP_BENCH)/.installed
	$(DEEP_BENCH)/bin/python -m pip install --quiet --ignore-requires-python --no-deps obp==0.5.7
	$(DEEP_BENCH)/bin/python -m pip install --quiet scikit-learn pandas seaborn pyyaml tqdm
	@touch $@

# OBP 0.5.2 (January 2022) made the README's synthetic table; it goes in a folder of its own, put
# first on the path for its one run, so that its own script and bellkit on its arrays sit side by side.
OBP_052 := .bench-obp-0.5.2
$(OBP_052)/.installed: $(DEEP_BENCH)/.obp
	$(DEEP_BENCH)/bin/python -m pip install --quiet --no-deps --ignore-requires-python --target $(OBP_052) obp==0.5.2
	@touch $@

bench-ope: $(DEEP_BENCH)/.obp $(OBP_052)/.installed
	rm -f benchmarks/results/ope.jsonl benchmarks/results/ope-obp-0.5.2.jsonl
	$(DEEP_BENCH)/bin/python -W ignore benchmarks/ope.py --json benchmarks/results/ope.jsonl \
		--plot docs/img/ope-rmse.png | tee benchmarks/results/ope.txt
	PYTHONPATH=$(OBP_052) $(DEEP_BENCH)/bin/python -W ignore benchmarks/ope.py --parts obp \
		--json benchmarks/results/ope-obp-0.5.2.jsonl | tee benchmarks/results/ope-obp-0.5.2.txt

# Where a user waits (the figures the test suite does not time): refusals, the explorer under load,
# Ctrl-C; and each notebook's run time, cold (an empty numba cache) and warm.
bench-responsiveness: $(STAMP)
	$(BIN)/python benchmarks/responsiveness.py --json benchmarks/results/responsiveness.json \
		| tee benchmarks/results/responsiveness.txt

bench-notebooks: $(STAMP)
	$(BIN)/python benchmarks/notebooks.py --cold --json benchmarks/results/notebooks-cold.json \
		| tee benchmarks/results/notebooks-cold.txt
	$(BIN)/python benchmarks/notebooks.py --json benchmarks/results/notebooks.json \
		| tee benchmarks/results/notebooks.txt

bench-sweep: $(STAMP)
	$(BIN)/python benchmarks/sweep.py --json benchmarks/results/sweep.json

# Exploration: rlberry-scool 0.7.3 (it needs gymnasium < 0.30) in its own environment, run as a subprocess.
EXPLORE_BENCH := .bench-explore-venv
$(EXPLORE_BENCH)/.installed:
	$(PYTHON) -m venv $(EXPLORE_BENCH)
	$(EXPLORE_BENCH)/bin/python -m pip install --quiet --upgrade pip
	$(EXPLORE_BENCH)/bin/python -m pip install --quiet rlberry-scool==0.7.3
	@touch $@

bench-exploration: $(STAMP) $(EXPLORE_BENCH)/.installed
	$(BIN)/python benchmarks/exploration.py --peer $(EXPLORE_BENCH)/bin/python \
		--json benchmarks/results/exploration.json | tee benchmarks/results/exploration.txt

clean:
	rm -rf $(VENV) .smoke-venv .numba-generic .bench-venv .bench-deep-venv .bench-explore-venv .bench-obp-0.5.2 .mypy_cache .ruff_cache .pytest_cache .hypothesis
