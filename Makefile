# On a fresh machine the first target you run creates .venv and installs the
# project into it (about 15 s); later runs reuse it.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
RUN    ?= default
ARGS   ?=

.PHONY: install lock test cartpole-demo train-g1 train-reference sweep bench clean-venv

install: $(STAMP)

# Python writes the bytecode of what it imports into .venv and src/ (a machine may
# turn that off with PYTHONDONTWRITEBYTECODE, which costs every process seconds of
# recompiling jax; uv installs without bytecode).
unexport PYTHONDONTWRITEBYTECODE

# constraints.txt pins every package's version (uv's too), so that a fresh machine
# resolves what the results were measured with. uv installs them in ~15 s where pip
# takes a minute; pip is the fallback where uv cannot be had.
$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q uv -c constraints.txt && \
	  $(VENV)/bin/uv pip install -q --python $(PY) -e ".[test]" -c constraints.txt || \
	  $(PY) -m pip install -q -e ".[test]" -c constraints.txt
	touch $(STAMP)

lock: $(STAMP)
	{ sed -n '1,3p' constraints.txt; $(PY) -m pip freeze --exclude-editable | grep -v '^-e'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

# Two workers, one test file each (module fixtures are built once), the longest files
# first (tests/conftest.py orders them): ~10 min on 2 cores.
test: $(STAMP)
	$(PY) -m pytest tests -n 2 --dist loadfile --no-loadscope-reorder --durations=15

cartpole-demo: $(STAMP)
	$(PY) -m ressafe_jax.cartpole_demo --run $(RUN) $(ARGS)

# ResSafe's residual safety filter on the G1 around the committed Baseline: a CPU
# smoke run of a few minutes here, the full setting on a GPU (--preset auto).
# E.g. ARGS="--actor-obs critic" or ARGS="--reference DIR@STEP ...".
train-g1: $(STAMP)
	$(PY) -m ressafe_jax.train_g1 --run $(RUN) $(ARGS)

# One tracking-policy variant end to end (data, train, evaluate, save); small on a
# CPU, full on a GPU. E.g. ARGS="--variants all --family both".
train-reference: $(STAMP)
	$(PY) -m ressafe_jax.train_reference --run $(RUN) $(ARGS)

sweep: $(STAMP)
	$(PY) -m ressafe_jax.sweep $(ARGS)

clean-venv:
	rm -rf $(VENV)

bench: $(STAMP)
	$(PY) -m ressafe_jax.bench g1-env $(ARGS)
