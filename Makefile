# The few commands everyone runs. `make test` is the one test command (CI runs it).
SHELL  := /bin/bash
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results
DIST   ?= dist
TARGET := $(or $(CARGO_TARGET_DIR),target)
# The extras each job installs beside the runtime: `make reproduce` the figures and the
# rendered frames only; `make install` (so test, lint, docs and bench) the dev and docs tools.
REPRODUCE_EXTRAS := plots,render
DEV_EXTRAS       := dev,docs

.PHONY: install test lint lint-rust lint-python rust-checks python-checks rust-test py-test \
	docs figures bench reproduce clean wheel sdist c-example imitation-peers-venv imitation-peers

$(BIN)/maturin:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip "maturin>=1.9,<2"

# Builds the extension (release) into this project's virtualenv with the extras $(1)
# (VIRTUAL_ENV pins the target even when another environment is active).
develop = VIRTUAL_ENV=$(abspath $(VENV)) $(BIN)/maturin develop --release --extras $(1)

# For developers: the extension with the test, lint and documentation tools.
install: $(BIN)/maturin
	$(call develop,$(DEV_EXTRAS))

lint: lint-rust lint-python

lint-rust:
	cargo fmt --all --check
	cargo clippy --all-targets --all-features --workspace -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p sapsom_rs -p sapsom_infer -p sapsom_capi

lint-python: install
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/mypy python/sapsom_rs
	$(BIN)/python -m mypy.stubtest sapsom_rs._core

# The benches are compiled (type-checked) by lint's clippy --all-targets; building them in
# the bench profile would recompile every dependency, so `make bench` does that.
rust-test:
	cargo test --workspace
	cargo build -p sapsom_infer
	cargo publish --dry-run --no-verify --allow-dirty -p sapsom_infer -p sapsom_rs

# pytest-xdist runs the test files in one process per CPU (each file whole in one, so
# a module's fixtures are built once).
py-test: install wheel sdist c-example
	SAPSOM_WHEEL="$$(ls $(DIST)/sapsom_rs-*-cp310-abi3-*.whl)" \
	SAPSOM_SDIST=$(DIST)/sapsom_rs-0.1.0.tar.gz SAPSOM_C_DECIDE=$(TARGET)/c/decide \
	SAPSOM_C_CARTPOLE=$(TARGET)/c/cartpole \
	SAPSOM_NO_STD_CHECK=$(TARGET)/release/examples/check_decisions \
	$(BIN)/python -m pytest -n auto --dist loadfile

# The abi3 wheel (CPython >= 3.10; maturin's auditwheel check picks the manylinux
# tag) and the sdist, into $(DIST)/ (emptied of earlier ones first).
wheel: $(BIN)/maturin
	rm -f $(DIST)/sapsom_rs-*.whl
	$(BIN)/maturin build --release --out $(DIST)

sdist: $(BIN)/maturin
	rm -f $(DIST)/sapsom_rs-*.tar.gz
	$(BIN)/maturin sdist --out $(DIST)

# The C examples (examples/c/decide.c, examples/c/cartpole.c) against the C
# ABI's static library, and sapsom_infer's check_decisions example built with
# the crate alone (its no_std code, as a firmware runs it).
c-example:
	cargo build --release -p sapsom_capi
	cargo build --release -p sapsom_infer --example check_decisions
	mkdir -p $(TARGET)/c
	for example in decide cartpole; do \
		gcc -O2 -std=c11 -Wall -Wextra -Werror -Iinclude examples/c/$$example.c \
			$(TARGET)/release/libsapsom_capi.a -lpthread -ldl -lm -o $(TARGET)/c/$$example \
			|| exit 1; \
	done

# The documentation site into site/ (mkdocs.yml, docs/); the API reference is read from
# the sources and the extension's stub, _core.pyi. Warnings fail it.
docs: install
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# The documentation's figures: every image the site and the README embed, drawn again by
# the project's own commands (`sapsom reproduce`, one `sapsom solve` per registered task,
# each seed and budget written in docs/figures/build.py), compressed into docs/assets/,
# with the pages' figure blocks and captions rewritten from the runs (docs/assets/figures.json).
# About 6.5 minutes of experiments on 2 cores, so `make docs` never runs it; commit what it
# writes.
figures: install
	$(BIN)/python docs/figures/build.py

# The Rust chain builds in cargo's dev profile, the Python chain in its release profile
# (the extension, the wheel, the C example), so the two run at once without waiting for
# each other's build lock; each line of output is prefixed by its chain's name.
rust-checks: lint-rust rust-test
python-checks: lint-python py-test docs

test:
	@set -o pipefail; \
	{ $(MAKE) --no-print-directory rust-checks 2>&1 | sed -u 's/^/rust   | /'; } & rust=$$!; \
	{ $(MAKE) --no-print-directory python-checks 2>&1 | sed -u 's/^/python | /'; } & python=$$!; \
	wait $$rust; rust_status=$$?; wait $$python; python_status=$$?; \
	echo "make test: rust checks exit $$rust_status, python checks exit $$python_status"; \
	test $$rust_status -eq 0 && test $$python_status -eq 0

bench: install
	cargo bench
	$(BIN)/python benches/compare.py

reproduce: $(BIN)/maturin
	$(call develop,$(REPRODUCE_EXTRAS))
	$(BIN)/sapsom reproduce --out $(OUT)

clean:
	cargo clean
	rm -rf $(VENV) $(OUT) site

# The peers' own environment for benches/imitation_peers.py: the imitation library 1.0.1
# pins gymnasium 0.29 and stable-baselines3 2.2, beside this project's gymnasium 1.4, so it
# lives in $(PEERS_VENV) (4.1 GB, about 2.5 min to build here). torch 1.13.1 is the oldest
# that stable-baselines3 2.2.1 accepts and the lightest Linux build on PyPI: 3.2 GB with its
# CUDA libraries, against 5.4 GB for torch 2.16 with its CUDA libraries and triton.
# mujoco 2.3.7 and imageio run gymnasium 0.29's v4 MuJoCo tasks; six is for torch 1.13's
# tensorboard writer, which imitation's logger loads.
PEERS_VENV ?= .venv-peers
PEERS_REQUIREMENTS := imitation==1.0.1 gymnasium==0.29.1 stable-baselines3==2.2.1 \
	torch==1.13.1 mujoco==2.3.7 imageio six "numpy>=1.24,<2"
PEERS_OUT ?= /tmp/peers

$(PEERS_VENV)/bin/python:
	$(PYTHON) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/pip install --quiet --upgrade pip
	$(PEERS_VENV)/bin/pip install --quiet $(PEERS_REQUIREMENTS)

imitation-peers-venv: $(PEERS_VENV)/bin/python

# Behaviour cloning and GAIL on examples/demos/ (stage A in $(PEERS_VENV)), beside
# `sapsom imitate` on each (its runs in $(PEERS_OUT)/sapsom/), then the table (stage B in
# $(VENV)): $(PEERS_OUT)/table.md and table.json. Long: GAIL runs up to 30 min each.
imitation-peers: imitation-peers-venv
	$(BIN)/python benches/imitation_peers.py run --out $(PEERS_OUT) \
		--peers-python $(PEERS_VENV)/bin/python --sapsom $(PEERS_OUT)/sapsom --run-sapsom \
		--solve-dir $(PEERS_OUT)/solve
