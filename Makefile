# The two commands a newcomer needs: `make reproduce-tables` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: help install test test-full lint bench bench-all fit-stability reproduce-tables \
        reproduce-extended reproduce-regimes reproduce-tiny clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-18s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@# setuptools announces every editable install with an information-only warning that asks
	@# nothing of the user; silenced so the log shows only what needs attention
	PYTHONWARNINGS="ignore:Editable installation:UserWarning" \
	    $(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)  ## create the virtual environment and install catalyst with its test extra

test: $(STAMP)  ## the default test suite (a few minutes on 2 cores)
	$(BIN)/python -m pytest -n 2 $(PYTEST_ARGS)

test-full: $(STAMP)  ## every test, including the slow soak tests
	$(BIN)/python -m pytest -n 2 -m "" $(PYTEST_ARGS)

lint: $(STAMP)  ## ruff
	$(BIN)/ruff check catalyst_cli tests bench

bench: $(STAMP)  ## the speed goal table, each row beside its reference measured in the same run and its goal (cold rows read from outputs/bench/cold_*.json) -> outputs/bench/bench.json
	$(BIN)/python -m bench goals

bench-all: $(STAMP)  ## every benchmark module (much longer) -> outputs/bench/bench.json
	$(BIN)/python -m bench

fit-stability: $(STAMP)  ## EM-initialisation spread of closed-loop results -> outputs/bench/fit_stability.json
	$(BIN)/python -m bench.fit_stability

reproduce-tables: $(STAMP)  ## the paper's Tables I and II and Figs. 3, 5, 6 -> outputs/report/
	$(BIN)/catalyst reproduce

reproduce-extended: $(STAMP)  ## beyond the paper: the models table (PPLM, LS, CAD, oracle) on two plants
	$(BIN)/catalyst reproduce experiment=extended

reproduce-regimes: $(STAMP)  ## beyond the paper: the regime map (mismatch, payload, sensing, budget, gains, DoF)
	$(BIN)/catalyst reproduce experiment=regimes

reproduce-tiny: $(STAMP)  ## the whole pipeline at tiny sizes, about a minute: a first check -> outputs/report/
	$(BIN)/catalyst reproduce experiment=tiny

clean:  ## remove the virtual environment (artifacts under outputs/ are kept)
	rm -rf $(VENV)
