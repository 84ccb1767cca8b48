# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test docs bench lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,mujoco,ros,docs]'
	touch $(STAMP)

# demo_out/ is this target's own folder: a second `make demo` replaces the first one's files
demo: $(STAMP)
	$(VENV)/bin/jaxpivot demo --out demo_out --force

# the suite's files spread over the cores (one file's tests stay on one worker, so its
# module fixtures are built once), handed out in collection order: the longest files first
# (tests/conftest.py); `pytest tests/test_X.py` runs one file in this process
test: $(STAMP)
	$(PY) -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

# the documentation site, into site/ (strict: any warning fails; NO_MKDOCS_2_WARNING quiets
# mkdocs-material's end-of-life banner, which is not a build warning)
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,mujoco,ros,docs,bench]'
	for f in benchmarks/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

lint: $(STAMP)
	$(VENV)/bin/ruff check jaxpivot tests benchmarks examples

clean:
	rm -rf $(VENV) demo_out site *.egg-info
