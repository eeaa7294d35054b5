# `make demo` and `make test` each create .venv if it is missing and install the project into it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install demo test train bench clean

# The pretrained PPO policies that `make demo` evaluates; `make train` remakes them.
MODELS := models/center_none models/track_none models/track_lccbf

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# torch first and pinned: it is a local CPU wheel, where an unpinned torch pulls a CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(PY) scripts/compare.py
	$(PY) scripts/evaluate.py --controllers linear --init-sets lccbf --episodes 10000 \
		--out results/paper_scenario
	$(PY) scripts/reproduce_paper.py --figures docs/figures
	$(PY) scripts/evaluate.py --controllers $(addsuffix /model.zip,$(MODELS)) --filters none lccbf \
		--episodes 1000 --out results/ppo_demo

train: install
	$(PY) -m agents.train --task center --filter none --timesteps 50000 --seed 0 \
		--out models/center_none --no-progress
	$(PY) -m agents.train --task track --filter none --timesteps 100000 --seed 0 \
		--out models/track_none --no-progress
	$(PY) -m agents.train --task track --filter lccbf --timesteps 100000 --seed 0 \
		--out models/track_lccbf --no-progress

test: install
	$(PY) -m ruff check .
	$(PY) -m pytest

bench: install
	$(PY) scripts/benchmark.py
	$(PY) scripts/benchmark_vector.py
	$(PY) scripts/benchmark_render.py
	$(PY) scripts/benchmark_ppo.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
