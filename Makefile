# One dev loop for developers and CI: make fmt lint test bench
PYTHON ?= python3

.PHONY: install fmt lint test bench demo

install:
	$(PYTHON) -m pip install ".[test]"

fmt:
	cargo fmt
	$(PYTHON) -m ruff format python tests

lint:
	cargo fmt --check
	cargo clippy --all-targets -- -D warnings
	cargo clippy --all-targets --features python -- -D warnings
	$(PYTHON) -m ruff check python tests

# The README's test command: installs the package with its test extra, then runs every test.
test: install
	cargo test
	$(PYTHON) -m pytest
	$(PYTHON) -m pytest benches -q  # each benchmark once, as a smoke test

bench:
	cargo bench
	$(PYTHON) -m pytest benches --benchmark-enable

demo:
	$(PYTHON) -m pip install .
	egocomp demo
