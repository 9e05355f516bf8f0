# tactilecli: two commands for a fresh machine.
#   make demo   set up .venv, run the whole representation pipeline on the embedded default
#   make test   set up .venv, run the lint gates (make lint: ruff, mypy), then the test suite
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DEMO_OUT ?= out/demo
JOBS ?= $(shell nproc 2>/dev/null || echo 2)

export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1

.PHONY: venv demo lint test bench clean lerobot-check

venv: $(STAMP)

# torch first, pinned to the CPU build that lies on this machine's disk: a bare `torch`
# requirement would pull a multi-GB CUDA build. pyproject.toml does not pin it.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $(STAMP)

demo: venv
	$(VENV)/bin/tactilecli demo --out $(DEMO_OUT) --jobs $(JOBS)

# ruff (pyflakes, bugbear, isort, pyupgrade) and mypy, configured in pyproject.toml; mypy keeps
# its cache in .mypy_cache (cold: about a minute of CPU, mostly torch's and numpy's stubs; warm: 2 s).
lint: venv
	$(PY) -m ruff check tactilecli tests benchmarks
	$(PY) -m mypy

# The hardware tests run franky-sim's 1 kHz loop in real time: they get a pytest call of their
# own, without parallel workers, after the rest (docs/hardware.md, section 7). Both calls run
# and the target fails if either failed. Each lists its slowest tests (--durations), so that a
# suite that grows shows where.
test: lint
	@$(PY) -m pytest -n $(JOBS) --dist loadgroup -q --durations=20 --ignore=tests/hardware; rest=$$?; \
	  $(PY) -m pytest -q -p no:xdist --durations=10 tests/hardware; hw=$$?; \
	  test $$rest -eq 0 -a $$hw -eq 0

bench: venv
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# LeRobot's own loader checks `tactilecli export lerobot` (docs/lerobot.md). LeRobot needs
# Python >= 3.12 (the toolkit's venv is 3.11), so it gets its own venv from pyenv's 3.12. PyPI
# has no CPU-only torch for Linux: lerobot's torch pulls the CUDA build (about 4 GB on disk).
LEROBOT_VENV ?= out/lerobot-venv
LEROBOT_PYTHON ?= $(firstword $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python) python3.12)
LEROBOT_VERSION ?= 0.7.1

$(LEROBOT_VENV)/.installed:
	@test -x $(LEROBOT_VENV)/bin/python || $(LEROBOT_PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/python -m pip install --quiet 'lerobot[dataset]==$(LEROBOT_VERSION)'
	@touch $@

lerobot-check: venv $(LEROBOT_VENV)/.installed
	LEROBOT_VENV=$(abspath $(LEROBOT_VENV)) $(PY) -m pytest -q -s -p no:xdist tests/export/test_lerobot_loader.py

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis .mypy_cache .ruff_cache
