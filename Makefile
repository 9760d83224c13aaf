# Set-up and main jobs.  From a fresh clone: `make demo`, then `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip -q --disable-pip-version-check

BLENDER_PYTHON ?= python3.11
BLENDER_VENV   := .venv-blender

.PHONY: demo test test-fast venv bench mutation clean blender-venv blender-addon blender-screenshot

$(VENV)/.created:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	touch $@

venv: $(VENV)/.created

$(VENV)/.demo: $(VENV)/.created pyproject.toml
	bash scripts/install-system-deps.sh --render
	$(PIP) install -e ".[demo]"
	$(PIP) install -e ".[cholmod]" || echo "note: no CHOLMOD (scikit-sparse did not build); cotan solves use cholespy" >&2
	touch $@

$(VENV)/.test: $(VENV)/.created pyproject.toml
	bash scripts/install-system-deps.sh
	$(PIP) install -e ".[test]"
	$(PIP) install -e ".[cholmod]" || echo "note: no CHOLMOD (scikit-sparse did not build); cotan solves use cholespy" >&2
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
	$(PY) -m pytest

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
# MUTATION_MARKERS picks the tests (PYTEST_ADDOPTS): by default the fast ones, MUTATION_MARKERS= runs all.
MUTATE ?= meshseq.spacetime.* meshseq.deform.* meshseq.modes.*
MUTATION_MARKERS ?= not realdata and not browser and not render and not blender and not slow
MUTATION_NICE ?= 15
MESHSEQ_DATA ?= $(abspath ../shared/data)
export MESHSEQ_DATA
mutation: $(VENV)/.test
	$(PIP) install -e ".[test,mutation]"
	PYTEST_ADDOPTS='$(if $(MUTATION_MARKERS),-m "$(MUTATION_MARKERS)")' \
	  nice -n $(MUTATION_NICE) $(VENV)/bin/mutmut run $(foreach m,$(MUTATE),"$(m)") || true
	$(VENV)/bin/mutmut results

clean:
	rm -rf out build dist src/*.egg-info .pytest_cache
