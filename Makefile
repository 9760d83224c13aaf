# Set-up and main jobs.  From a fresh clone: `make demo`, then `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip -q --disable-pip-version-check

.PHONY: demo test venv bench clean

$(VENV)/.created:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	touch $@

venv: $(VENV)/.created

$(VENV)/.demo: $(VENV)/.created pyproject.toml
	bash scripts/install-system-deps.sh --render
	$(PIP) install -e ".[demo]"
	touch $@

$(VENV)/.test: $(VENV)/.created pyproject.toml
	bash scripts/install-system-deps.sh
	$(PIP) install -e ".[test]"
	touch $@

demo: $(VENV)/.demo
	$(PY) -m meshseq.demo --out out/

test: $(VENV)/.test
	$(PY) -m pytest

bench: $(VENV)/.test
	$(PY) benchmarks/run_all.py

clean:
	rm -rf out build dist src/*.egg-info .pytest_cache
