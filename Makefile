# make run   : set up .venv if missing, then play the Sec. 6.5.1 game, every service its own process
# make test  : set up .venv if missing, then run the test suite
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

test: $(STAMP)
	$(BIN)/python -m pytest -q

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
