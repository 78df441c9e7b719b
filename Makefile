# One dev loop for developers and CI: make fmt lint test bench
PYTHON ?= python3

.PHONY: install fmt lint test bench demo fuzz

install:
	MATURIN_PEP517_ARGS="--features test-hooks" $(PYTHON) -m pip install ".[test]"

fmt:
	cargo fmt
	$(PYTHON) -m ruff format python tests benches rust/testdata

lint:
	cargo fmt --check
	cargo clippy --all-targets -- -D warnings
	cargo clippy --all-targets --features python -- -D warnings
	$(PYTHON) -m ruff check python tests benches rust/testdata
	$(PYTHON) -m ruff format --check python tests benches rust/testdata

# The README's test command: installs the package with its test extra, then runs every test.
test: install
	cargo test
	$(PYTHON) -m pytest
	$(PYTHON) -m pytest benches -q  # each benchmark once, as a smoke test
	cargo bench --bench core -- --test  # each Criterion bench once, as a smoke test
	$(MAKE) fuzz

# The atheris fuzz target on estimate_motion's input path, for a bounded time. New inputs go to a
# scratch directory; a crash lands in tests/fuzz/crashes/ (keep it: test_fuzz_regressions replays it).
fuzz:
	$(PYTHON) tests/fuzz/fuzz_estimate_motion.py -max_total_time=60 -seed=1 -timeout=30 -rss_limit_mb=4096 \
		-artifact_prefix=tests/fuzz/crashes/ $$(mktemp -d) tests/fuzz/corpus

bench:
	cargo bench
	$(PYTHON) -m pytest benches --benchmark-enable

demo:
	$(PYTHON) -m pip install .
	egocomp demo
