# `make demo` and `make test` each create .venv if it is missing and install the project into it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# A second environment with the core dependencies only (no extra), for `make test-base`.
BASE_VENV := .venv-base
BASE_PY := $(BASE_VENV)/bin/python
BASE_STAMP := $(BASE_VENV)/.installed
# OmniSafe 0.5.0's own environment (gymnasium 0.28.1, numpy < 1.24), for `make omnisafe-benchmark`.
OMNISAFE_VENV := .venv-omnisafe
OMNISAFE_PY := $(OMNISAFE_VENV)/bin/python
OMNISAFE_STAMP := $(OMNISAFE_VENV)/.installed
# Where `make train` writes; `make train MODELS_OUT=agents/policies` remakes the shipped policies.
MODELS_OUT ?= results/models

.PHONY: install demo test test-base typecheck train safe-rl omnisafe-env omnisafe-benchmark bench clean

# The pretrained PPO policies that `make demo` evaluates.
MODELS := agents/policies/center_none agents/policies/track_none agents/policies/track_lccbf

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	# torch first and pinned: it is a local CPU wheel, where an unpinned torch pulls a CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[all]"
	touch $(STAMP)

$(BASE_STAMP): pyproject.toml
	test -x $(BASE_PY) || $(PYTHON) -m venv $(BASE_VENV)
	$(BASE_PY) -m pip install --quiet -e . pytest hypothesis
	touch $(BASE_STAMP)

install: $(STAMP)

demo: install
	$(PY) scripts/compare.py
	$(PY) scripts/evaluate.py --controllers linear --init-sets lccbf --episodes 10000 \
		--out results/paper_scenario
	$(PY) scripts/reproduce_paper.py --figures docs/figures
	$(PY) scripts/record.py --out docs/figures/filters.gif
	$(PY) scripts/ppo_experiments.py --plot-only docs/results/ppo_experiments.json \
		--regenerate-docs
	$(PY) scripts/evaluate.py --controllers $(addsuffix /model.zip,$(MODELS)) --filters none lccbf \
		--episodes 1000 --out results/ppo_demo
	$(PY) scripts/curved_roads.py --episodes 400 --roads curve random --periods 0.01 --radii 50 \
		--filters none cbf lccbf lccbf:curvature --out results/curved_roads_demo.json
	$(PY) scripts/curved_figure.py --figure docs/figures/curved_road.png
	$(PY) scripts/robustness.py --episodes 400 --axes lag dynamic --filters none cbf lccbf \
		--margins 0.1 0.3 --out results/robustness_demo.json
	$(PY) scripts/robustness_figure.py --results results/robustness_demo.json \
		--figure results/robustness_demo.png
	$(PY) scripts/robustness_figure.py --remedies docs/results/remedies.json \
		--figure docs/figures/robustness.png
	$(PY) scripts/tyre_filters.py --episodes 400 --dt 0.05 --parts dynamic sets \
		--out results/tyre_filters_demo.json
	$(PY) scripts/tyre_filters_figure.py --sets docs/figures/tyre_sets.png \
		--map docs/figures/tyre_map.png
	$(PY) -m agents.sweep --filters none lccbf --penalties 0 1 --seeds 0 --timesteps 4096 \
		--episodes 200 --out results/sweep_demo
	$(PY) scripts/safe_rl_figure.py --results results/sweep_demo/results.json \
		--figure results/sweep_demo/safe_rl.png
	$(PY) scripts/safe_rl_figure.py --figure docs/figures/safe_rl.png

# The safe-RL comparison of the README: four sweeps into one folder, 33 trials on local Ray.
SAFE_RL := $(PY) -m agents.sweep --tasks track --seeds 0 1 2 --timesteps 100000 --episodes 1000 \
	--out results/safe_rl
safe-rl: install
	$(SAFE_RL) --filters none --cost-limits none 2 20 --lagrangians ppo-lag shaped
	$(SAFE_RL) --filters lccbf --penalties 0 0.1 1 10
	$(SAFE_RL) --filters lccbf --corrected-actions on
	$(SAFE_RL) --filters lccbf --censored-actions on
	$(PY) scripts/safe_rl_figure.py --results results/safe_rl/results.json \
		--figure results/safe_rl/safe_rl.png

# OmniSafe beside the project's safe RL (docs/safe_rl.md): not in CI. The environment is about
# 1.7 GB (under a minute to build from pip's cache); OmniSafe's 9 runs train in about 5 minutes,
# after make safe-rl's (about 11 minutes the first time).
$(OMNISAFE_STAMP): integrations/omnisafe/requirements.txt
	test -x $(OMNISAFE_PY) || $(PYTHON) -m venv $(OMNISAFE_VENV)
	$(OMNISAFE_PY) -m pip install --quiet torch==2.13.0
	$(OMNISAFE_PY) -m pip install --quiet -r integrations/omnisafe/requirements.txt
	# Their own pins clash (pygame 2.1.0 has no Python 3.11 wheel): installed without them.
	$(OMNISAFE_PY) -m pip install --quiet --no-deps omnisafe==0.5.0 safety-gymnasium==1.0.0 \
		gymnasium-robotics==1.2.2 pettingzoo==1.23.1
	$(OMNISAFE_PY) integrations/omnisafe/patch_safety_gymnasium.py
	touch $(OMNISAFE_STAMP)

omnisafe-env: $(OMNISAFE_STAMP)

omnisafe-benchmark: safe-rl omnisafe-env
	$(PY) scripts/omnisafe_benchmark.py --algos PPOLag CPO FOCOPS --seeds 0 1 2 --out results/omnisafe
	$(PY) scripts/omnisafe_figure.py --results results/omnisafe/benchmark.json \
		--figure results/omnisafe/benchmark.png

train: install
	$(PY) -m agents.train --task center --filter none --timesteps 50000 --seed 0 \
		--out $(MODELS_OUT)/center_none --no-progress
	$(PY) -m agents.train --task track --filter none --timesteps 100000 --seed 0 \
		--out $(MODELS_OUT)/track_none --no-progress
	$(PY) -m agents.train --task track --filter lccbf --timesteps 100000 --seed 0 \
		--out $(MODELS_OUT)/track_lccbf --no-progress

typecheck: install
	$(PY) -m mypy

# The tests that need no extra, on the core dependencies alone; the rest skip themselves.
test-base: $(BASE_STAMP)
	$(BASE_PY) -m pytest -q -m "not slow" -p no:cacheprovider

test: install typecheck test-base
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m pytest
	# The docs, strictly (a warning fails), into a folder that is removed after.
	DOCS_TMP=$$(mktemp -d) && NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict \
		-d "$$DOCS_TMP" && rm -rf "$$DOCS_TMP"

.PHONY: docs
# The documentation site (mkdocs-material, the docs extra) into site/; a warning fails the build.
docs: install
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict -d site

bench: install
	$(PY) scripts/benchmark.py
	$(PY) scripts/benchmark_vector.py
	$(PY) scripts/benchmark_reset.py
	$(PY) scripts/benchmark_render.py
	$(PY) scripts/benchmark_ppo.py

clean:
	rm -rf $(VENV) $(BASE_VENV) $(OMNISAFE_VENV) .pytest_cache .ruff_cache .mypy_cache .hypothesis
