# Set-up and main jobs.  From a fresh clone: `make demo`, then `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip -q --disable-pip-version-check

BLENDER_PYTHON ?= python3.11
BLENDER_VENV   := .venv-blender

.PHONY: demo test test-fast venv bench mutation clean blender-venv blender-addon blender-screenshot

# The markers (.created, .demo, .test) stand for set-up steps done.  A venv without them (made by hand, or
# by an older Makefile) counts as set up when scripts/venv_ready.py finds meshseq installed from this checkout
# with every requirement of the extra: then make only writes the marker (no new venv, no system packages,
# no pip); `rm .venv/.test` after that still skips, `rm -rf .venv` starts afresh.
READY = $(PY) scripts/venv_ready.py

$(VENV)/.created:
	@if [ -x $(PY) ] && $(PY) -c "" 2>/dev/null; then echo "make: using the existing $(VENV) ($$($(PY) -V))"; \
	else $(PYTHON) -m venv $(VENV) && $(PIP) install --upgrade pip; fi
	touch $@

venv: $(VENV)/.created

$(VENV)/.demo: $(VENV)/.created pyproject.toml
	@if $(READY) demo 2>/dev/null; then echo "make: $(VENV) already has meshseq[demo] from this checkout"; else \
	  bash scripts/install-system-deps.sh --render && \
	  $(PIP) install -e ".[demo]" && \
	  { $(PIP) install -e ".[cholmod]" || echo "note: no CHOLMOD (scikit-sparse did not build); cotan solves use cholespy" >&2; }; fi
	touch $@

$(VENV)/.test: $(VENV)/.created pyproject.toml
	@if $(READY) test 2>/dev/null; then echo "make: $(VENV) already has meshseq[test] from this checkout"; else \
	  bash scripts/install-system-deps.sh && \
	  $(PIP) install -e ".[test]" && \
	  { $(PIP) install -e ".[cholmod]" || echo "note: no CHOLMOD (scikit-sparse did not build); cotan solves use cholespy" >&2; }; fi
	touch $@

demo: $(VENV)/.demo
	$(PY) -m meshseq.demo --out out/

# bpy (Blender as a module, ~1 GB) for tests/blender; one line and skipped tests where it cannot install
$(BLENDER_VENV)/.done: blender/requirements.txt
	@bash scripts/install-blender-venv.sh $(BLENDER_PYTHON) $(BLENDER_VENV)

blender-venv: $(BLENDER_VENV)/.done

# the Blender extension zip (Edit > Preferences > Get Extensions > Install from Disk)
blender-addon:
	$(PYTHON) scripts/build_blender_addon.py dist

# re-render docs/images/blender_edit.png with the add-on test's scene
blender-screenshot: $(VENV)/.test blender-venv
	MESHSEQ_SCREENSHOT=docs/images/blender_edit.png $(PY) -m pytest -q tests/blender/test_addon.py

# the full suite (CI runs it): real data, browser, render, Blender and slow tests included
test: $(VENV)/.test blender-venv
	$(PY) -m pytest --durations=25

# the quick loop (under a minute here): everything but the markers below (tests/conftest.py applies them)
FAST_MARKERS := not realdata and not browser and not render and not blender and not slow
test-fast: $(VENV)/.test
	$(PY) -m pytest -q -m "$(FAST_MARKERS)"

bench: $(VENV)/.test
	$(PY) benchmarks/run_all.py

# mutation testing of the solver stages (issue 9; docs/testing.md); long: on demand, never in CI.  mutmut 3
# reads [tool.mutmut] in pyproject.toml (what is mutated, which test folders run) and works in ./mutants/
# (kept between runs: the test map of the first run is reused, `rm -rf mutants` starts afresh).
# MUTATE narrows the run to mutant names (globs), e.g. MUTATE='meshseq.spacetime.interpolation.*';
# MUTATION_MARKERS picks the tests (PYTEST_ADDOPTS): by default the fast ones, MUTATION_MARKERS= runs all;
# MUTATION_ADDOPTS adds pytest options, e.g. MUTATION_ADDOPTS='--ignore=tests/spacetime/test_stream.py'
# (no single quotes inside).  Both commands get the same PYTEST_ADDOPTS: with other options mutmut sees
# "changed tests" and collects its test map again (docs/testing.md).
MUTATE ?= meshseq.spacetime.* meshseq.deform.* meshseq.modes.*
MUTATION_MARKERS ?= not realdata and not browser and not render and not blender and not slow
MUTATION_ADDOPTS ?=
MUTATION_NICE ?= 15
MESHSEQ_DATA ?= $(abspath ../shared/data)
export MESHSEQ_DATA
MUTATION_ENV = PYTEST_ADDOPTS='$(strip $(if $(MUTATION_MARKERS),-m "$(MUTATION_MARKERS)") $(MUTATION_ADDOPTS))'
mutation: $(VENV)/.test
	@$(READY) test mutation 2>/dev/null || $(PIP) install -e ".[test,mutation]"
	$(MUTATION_ENV) nice -n $(MUTATION_NICE) $(VENV)/bin/mutmut run $(foreach m,$(MUTATE),"$(m)") || true
	$(MUTATION_ENV) $(VENV)/bin/mutmut results

clean:
	rm -rf out build dist src/*.egg-info .pytest_cache
