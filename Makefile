# make run   : set up .venv if missing, then play the Sec. 6.5.1 game, every service its own process
# make test  : set up .venv if missing, then run the test suite (two phases, below)
# make bench : benchmarks (tests/bench), results under tests/bench/out/
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/swerve run

# make test in two phases, one exit status (non-zero if either failed; both summaries shown):
# 1. `not realtime`: the unit tests, the long single-process numerical checks (`slow`) and the
#    multi-process runs that are not real time (`batch`) on two pytest-xdist workers
#    (tests/conftest.py): CPU-bound work beside CPU-bound work;
# 2. `realtime` (tests/conftest.py: `e2e`, neither `slow` nor `batch` -- the live games) alone,
#    one test at a time in one process: a live game beside a busy worker loses messages here.
test: $(STAMP)
	@failed=""; \
	echo "make test, phase 1 of 2: pytest -m 'not realtime' (two workers)"; \
	$(BIN)/python -m pytest -q -m 'not realtime' || failed="$$failed 1"; \
	echo "make test, phase 2 of 2: pytest -m realtime (one process)"; \
	$(BIN)/python -m pytest -q -m realtime || failed="$$failed 2"; \
	if [ -n "$$failed" ]; then echo "make test: FAILED in phase$$failed"; exit 1; fi

bench: $(STAMP)
	mkdir -p tests/bench/out
	$(BIN)/python tests/bench/bench_update.py
	$(BIN)/python tests/bench/bench_fig510.py 51
	$(BIN)/python tests/bench/bench_fig511.py
	$(BIN)/python tests/bench/bench_lambda.py 51 101
	$(BIN)/python tests/bench/bench_bus.py
	$(BIN)/python tests/bench/bench_timing.py
	$(BIN)/python tests/bench/bench_oi.py
	$(BIN)/python tests/bench/bench_leftturn.py
	$(BIN)/python tests/bench/bench_planner.py
	$(BIN)/python tests/bench/bench_speed_estimate.py
	$(BIN)/python tests/bench/bench_sensors.py
	$(BIN)/python tests/bench/bench_netns.py
	$(BIN)/python tests/bench/bench_matrix_lp.py
	$(BIN)/python tests/bench/bench_nash.py

clean:
	rm -rf $(VENV) runs tests/bench/out
