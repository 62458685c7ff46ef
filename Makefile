# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
SCENES ?= 4
DEMO_OUT ?= demo_out

.PHONY: demo test test-fast lint install install-test clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

demo: $(VENV)/.installed
	$(VENV)/bin/scenegen build --scenes $(SCENES) --preset preview --shard-size 2 --out $(DEMO_OUT) --force
	$(VENV)/bin/scenegen qa $(DEMO_OUT)

test: $(VENV)/.installed-test
	$(PY) -m pytest -q

# pure-Python tests only (no Blender renders, no long runs): under 30 s
test-fast: $(VENV)/.installed-test
	$(PY) -m pytest -q -m "not blender and not slow"

lint: $(VENV)/.installed-test
	$(VENV)/bin/ruff check scenegen tests benchmarks materials manifests examples

clean:
	rm -rf $(VENV) $(DEMO_OUT)
