# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
SCENES ?= 4
DEMO_OUT ?= demo_out

# The trainer's side: `pip install scenegen` (no extras) in venvs of their own, one with
# Python 3.13 and the newest numpy and pyarrow, one with Python 3.10 and the oldest versions
# pyproject.toml allows. tests/test_reader_install.py reads a dataset built in .venv with each
# and checks those versions (the README names them); a missing interpreter stops the
# install with what to do, never a silent fallback to another Python.
find_python = $(shell p=$$(command -v python$(1)) && $$p -c '' 2>/dev/null && echo $$p && exit; \
  d=$$(ls -d $$HOME/.pyenv/versions/$(1).* 2>/dev/null | tail -1); \
  [ -x "$$d/bin/python" ] && echo $$d/bin/python)
READER_PYTHON ?= $(call find_python,3.13)
OLDEST_PYTHON ?= $(call find_python,3.10)
need_python = @test -n "$(1)" || { echo "make: no Python $(2) found (python$(2) on PATH or \
  ~/.pyenv/versions/$(2).*): install it (pyenv install $(2)) or give its path, make test \
  $(3)=/path/to/python$(2)"; exit 1; }
READER_VENV := .venv-reader
OLDEST_VENV := .venv-reader-oldest
OLDEST_PINS := "numpy==1.26.*" "pyarrow==15.*" "scipy==1.11.*" "tqdm==4.60.*"

.PHONY: demo test test-fast lint lock install install-test install-readers install-slurm install-bop-toolkit install-hf peers-venv clean

# the build environment from the lock of exact versions (constraints/build-py311.txt): the
# same config hash makes the same data from a fresh install on any day (README, "Same hash,
# same data"); pyproject.toml's ranges stay for the reader
LOCK := constraints/build-py311.txt
$(VENV)/.installed: pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c $(LOCK) -e '.[build]'
	touch $@

# torch for tests/test_learn.py and the recipe benchmark (never a scenegen dependency):
# exactly 2.13.0, the CPU build that lies on these machines' disk (a newer or unpinned torch
# pulls a CUDA build of several GB)
$(VENV)/.installed-test: $(VENV)/.installed
	$(PY) -m pip install --quiet -c $(LOCK) -e '.[build,test]'
	$(PY) -m pip install --quiet -c $(LOCK) torch==2.13.0
	touch $@

$(READER_VENV)/.installed: pyproject.toml $(shell find scenegen -name '*.py')
	$(call need_python,$(READER_PYTHON),3.13,READER_PYTHON)
	rm -rf $(READER_VENV) build  # (a stale build/lib of an older layout would be installed too)
	$(READER_PYTHON) -m venv $(READER_VENV)
	$(READER_VENV)/bin/python -m pip install --quiet . "numpy>=2"
	touch $@

$(OLDEST_VENV)/.installed: pyproject.toml $(shell find scenegen -name '*.py')
	$(call need_python,$(OLDEST_PYTHON),3.10,OLDEST_PYTHON)
	rm -rf $(OLDEST_VENV) build
	$(OLDEST_PYTHON) -m venv $(OLDEST_VENV)
	$(OLDEST_VENV)/bin/python -m pip install --quiet . $(OLDEST_PINS)
	touch $@

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test
install-readers: $(READER_VENV)/.installed $(OLDEST_VENV)/.installed

# a real single-node SLURM for the cluster tests (Debian packages; root, as CI is): nothing
# when it is already installed or when not root (those tests then skip, saying so)
install-slurm:
	@if [ "$$(id -u)" = 0 ]; then render_jobs/local_slurm.sh install; \
	else echo "not root: the SLURM tests will be skipped"; fi

# the BOP toolkit at the pinned commit, from ../shared/thirdparty/ (it is on no registry), in
# a venv of its own (editable, as its eval scripts need; pycocotools for scene_gt_coco.json)
# for tests/test_bop_toolkit.py: nothing where the archive is absent (a user's clone; that
# test then skips, saying so)
BOP_TARBALL ?= ../shared/thirdparty/bop_toolkit-cea62d6.tar.gz
BOP_VENV := .venv-bop
install-bop-toolkit:
	@if [ ! -f $(BOP_TARBALL) ]; then echo "no $(BOP_TARBALL): the BOP toolkit test will be skipped"; \
	elif [ ! -f $(BOP_VENV)/.installed ] || [ $(BOP_TARBALL) -nt $(BOP_VENV)/.installed ]; then \
	  rm -rf $(BOP_VENV) && $(PYTHON) -m venv $(BOP_VENV) && mkdir -p $(BOP_VENV)/src && \
	  tar -xzf $(BOP_TARBALL) -C $(BOP_VENV)/src && \
	  $(BOP_VENV)/bin/python -m pip install --quiet -e $(BOP_VENV)/src/bop_toolkit pycocotools && \
	  touch $(BOP_VENV)/.installed; fi

# Hugging Face `datasets` (and Pillow, its Image decoder) in a venv of its own, without
# scenegen: tests/test_export_hf.py loads an `export hf` folder with it as a user would.
# `datasets` needs numpy 2, which bpy refuses, so it cannot live in .venv
HF_VENV := .venv-hf
$(HF_VENV)/.installed:
	$(call need_python,$(READER_PYTHON),3.13,READER_PYTHON)
	rm -rf $(HF_VENV)
	$(READER_PYTHON) -m venv $(HF_VENV)
	$(HF_VENV)/bin/python -m pip install --quiet "datasets>=4" pillow
	touch $@
install-hf: $(HF_VENV)/.installed

# the peers of scenegen's loader for benchmarks/reader/bench_peer_loaders.py (by hand, never
# in `make test`): torch, Hugging Face `datasets` (numpy 2) and `webdataset`, on Python 3.11
# for the CPU torch build on disk
PEERS_VENV := .venv-peers
$(PEERS_VENV)/.installed:
	rm -rf $(PEERS_VENV)
	$(PYTHON) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/python -m pip install --quiet torch==2.13.0 "datasets>=4" pillow webdataset
	touch $@
peers-venv: $(PEERS_VENV)/.installed

demo: $(VENV)/.installed
	$(VENV)/bin/scenegen build --scenes $(SCENES) --preset preview --shard-size 2 --out $(DEMO_OUT) --force
	$(VENV)/bin/scenegen qa $(DEMO_OUT)

# two test processes (pytest-xdist), each test file in one of them (its module fixtures built
# once): the README's quick start says how long it takes on a 2-core machine
TEST_WORKERS ?= 2
test: $(VENV)/.installed-test install-readers install-slurm install-bop-toolkit install-hf lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# pure-Python tests only (no Blender renders, no long runs)
test-fast: $(VENV)/.installed-test
	$(PY) -m pytest -q -m "not blender and not slow"

lint: $(VENV)/.installed-test
	$(VENV)/bin/ruff check scenegen tests benchmarks materials manifests examples

# the lock written again from what pyproject.toml resolves to today, in a fresh venv (a
# change of it can change data: tests/test_reproducible.py then says so)
lock:
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet --upgrade pip
	.venv-lock/bin/python -m pip install --quiet -e '.[build,test]' torch==2.13.0
	{ sed -n '/^#/p' $(LOCK); .venv-lock/bin/python -m pip freeze --exclude-editable | grep -v '^torch=='; } > $(LOCK).new
	mv $(LOCK).new $(LOCK) && rm -rf .venv-lock

clean:
	rm -rf $(VENV) $(READER_VENV) $(OLDEST_VENV) $(HF_VENV) $(BOP_VENV) $(DEMO_OUT)
