# The few commands everyone runs. `make test` is the one test command (CI runs it).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results

.PHONY: install test lint rust-test py-test bench reproduce clean

$(BIN)/maturin:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip "maturin>=1.9,<2"

# Builds the extension (release) into this project's virtualenv with the dev tools
# (VIRTUAL_ENV pins the target even when another environment is active).
install: $(BIN)/maturin
	VIRTUAL_ENV=$(abspath $(VENV)) $(BIN)/maturin develop --release --extras dev

lint: install
	cargo fmt --check
	cargo clippy --all-targets --all-features -- -D warnings
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/mypy python/sapsom_rs
	$(BIN)/python -m mypy.stubtest sapsom_rs._core

rust-test:
	cargo test
	cargo bench --no-run

py-test: install
	$(BIN)/python -m pytest

test: lint rust-test py-test

bench: install
	cargo bench
	$(BIN)/python benches/compare.py

reproduce: install
	$(BIN)/sapsom reproduce --out $(OUT)

clean:
	cargo clean
	rm -rf $(VENV) $(OUT)
