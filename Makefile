# The two set-up commands of the README: `make reproduce` and `make test`.
# Both create the virtual environment .venv on first use (or when pyproject.toml changes).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: reproduce studies bench mutation test lint docs venv clean

# One BLAS thread, as the committed paper, DARE-vs-SDP, feedback-design, bias-limit and H∞-bound
# reports were made (the older ones may not have been).  With two the round-off differs (the
# paper study's Markov error 3.35e-12 against 1.01e-12; the first LMI design's H2 2.370 against
# 2.386, and an H∞-bounded design that one count solves and the other does not), so a report is
# byte-identical to the committed one, on any machine, only single-threaded.
ONE_THREAD := OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

## Run the paper study; writes reports/paper_two_mass/
reproduce: $(STAMP)
	$(ONE_THREAD) $(BIN)/python -m studies.paper_two_mass

## Run every study (over an hour: the feedback-design and implementation studies, the Monte Carlo,
## the DARE-vs-SDP comparison and the mass chain take the most)
studies: reproduce
	$(ONE_THREAD) $(BIN)/python -m studies.dare_vs_sdp
	$(ONE_THREAD) $(BIN)/python -m studies.compliance_methods
	$(ONE_THREAD) $(BIN)/python -m studies.slow_mode
	$(ONE_THREAD) $(BIN)/python -m studies.bias_drift
	$(ONE_THREAD) $(BIN)/python -m studies.design_tradeoffs
	$(ONE_THREAD) $(BIN)/python -m studies.mass_chain
	$(ONE_THREAD) $(BIN)/python -m studies.integral_action
	$(ONE_THREAD) $(BIN)/python -m studies.feedback_design
	$(ONE_THREAD) $(BIN)/python -m studies.bias_limit
	$(ONE_THREAD) $(BIN)/python -m studies.hinf_bound
	$(ONE_THREAD) $(BIN)/python -m studies.implementation
	$(ONE_THREAD) $(BIN)/python -m studies.monte_carlo

## The identification benchmark against public tools and the real-data study (installs the
## optional peers)
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	$(BIN)/python -m studies.identification_benchmark
	$(BIN)/python -m studies.real_data

## Mutation testing of the modules users trust (mutmut, configured in pyproject.toml); not part
## of `make test`: about two hours on 2 cores. Writes reports/mutation/
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[mutation]'
	$(BIN)/python -m studies.mutation_testing --coverage

## Run the test suite: one pytest-xdist worker per core, whole files per worker (module
## fixtures computed once), one BLAS thread per worker (two workers with two BLAS threads each
## oversubscribe a 2-core machine)
test: $(STAMP)
	$(ONE_THREAD) $(BIN)/python -m pytest -q -n auto --dist loadfile

## Style (ruff) and types (mypy, configured in pyproject.toml)
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

## The API reference and the paper notes as HTML (Sphinx, autodoc + numpydoc); warnings are errors
docs: $(STAMP)
	$(BIN)/python -m sphinx -W --keep-going -q -b html docs docs/_build/html

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info mutants
