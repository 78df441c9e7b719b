# One dev loop for developers and CI: make dev fmt lint docs test bench
PYTHON ?= python3
# What ruff checks and formats (it also formats the Python examples in docs/*.md).
PY_PATHS = python tests benches rust/testdata docs

.PHONY: install dev fmt lint docs results figures test bench demo fuzz

# Everything the dev loop needs, from the repo's own files: the package with its dev extra
# (ruff, mypy, maturin, and the test and docs extras), built with the bindings' test hooks.
install:
	MATURIN_PEP517_ARGS="--features test-hooks" $(PYTHON) -m pip install ".[dev]"

# The quick loop: rebuild the Rust core into the current environment (a virtualenv) in place.
dev:
	VIRTUAL_ENV="$$($(PYTHON) -c 'import sys; print(sys.prefix)')" $(PYTHON) -m maturin develop --release --features test-hooks

fmt:
	cargo fmt
	$(PYTHON) -m ruff format $(PY_PATHS)

# Needs the package installed (stubtest and mypy import it): make install or make dev first.
lint:
	$(PYTHON) -m ruff check $(PY_PATHS)
	$(PYTHON) -m ruff format --check $(PY_PATHS)
	cargo fmt --check
	cargo clippy --all-targets -- -D warnings
	cargo clippy --all-targets --features python -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps
	$(PYTHON) -m mypy.stubtest egocomp._core --allowlist tests/stubtest_allowlist.txt
	$(PYTHON) -m mypy python/egocomp

# The site, from the installed package's docstrings; warnings are errors.
docs:
	$(PYTHON) -m sphinx -W --keep-going -b html docs docs/_build/html

# Regenerate docs/results/*.md (a few minutes; see docs/results/make_results.py --help).
results:
	$(PYTHON) docs/results/make_results.py

# Regenerate the README's picture, docs/_static/before_after.png.
figures:
	$(PYTHON) docs/make_figures.py

# The README's test command: installs the package with its extras, then runs every test.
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
