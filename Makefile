# `make demo` and `make test` each create .venv if it is missing and install the project into it.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install demo test lint bench clean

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

test: install
	$(PY) -m ruff check .
	$(PY) -m pytest

bench: install
	$(PY) scripts/benchmark.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
