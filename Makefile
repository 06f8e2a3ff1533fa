# make run   : set up .venv if missing, then compute V* and the partition and draw them (Ch. 6)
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
	mkdir -p runs/latest
	$(BIN)/swerve solve hji --grid 101 --out runs/latest/V.npz
	$(BIN)/swerve plot runs/latest/V.npz --out runs/latest/V.png
	$(BIN)/swerve solve partition --grid 101 --ve-hat 1.0 --out runs/latest/P.npz
	$(BIN)/swerve plot runs/latest/P.npz --out runs/latest/P.png
	@echo "pictures in runs/latest/"

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	mkdir -p tests/bench/out
	$(BIN)/python tests/bench/bench_update.py
	$(BIN)/python tests/bench/bench_fig510.py 51
	$(BIN)/python tests/bench/bench_lambda.py 51 101

clean:
	rm -rf $(VENV) runs tests/bench/out
