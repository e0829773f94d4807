# Two commands do everything on a fresh machine (Python >= 3.11 with pip):
#   make fig6   # the main job: Fig. 6 sweep (analytic objects, CPU) -> results/fig6/
#   make test   # the test suite
# Both create .venv and install the project with its dev extra first.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: fig6 figures test test-slow lint bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $(STAMP)

fig6: $(STAMP)
	$(BIN)/python -m sweeps.umbral --out results/fig6 $(ARGS)

figures: $(STAMP)
	$(BIN)/python -m sweeps.figures --out results/figures $(ARGS)

# the suite's JAX compilation cache: .jax_cache/ (cold in a fresh clone, warm on a rerun)
test: $(STAMP)
	STIFFJAX_TEST_JAX_CACHE=$(CURDIR)/.jax_cache $(BIN)/python -m pytest -m "not slow" $(ARGS)

# the tests marked slow (minutes each on 2 cores: documented commands run small); CI runs them second
test-slow: $(STAMP)
	STIFFJAX_TEST_JAX_CACHE=$(CURDIR)/.jax_cache $(BIN)/python -m pytest -m slow $(ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python -m benchmarks.estimator_bench $(ARGS)

clean:
	rm -rf $(VENV) results .hypothesis .pytest_cache .jax_cache
