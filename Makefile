# One dev loop for developers and CI: make dev fmt lint check docs test bench
PYTHON ?= python3
# What ruff checks and formats (it also formats the Python examples in docs/*.md).
PY_PATHS = python tests benches rust/testdata docs .ci
# Where $(PYTHON)'s packages put their commands (zizmor).
SCRIPTS = $(shell $(PYTHON) -c 'import sysconfig; print(sysconfig.get_path("scripts"))')

.PHONY: install dev fmt lint check docs results figures test test-portable bench demo fuzz sdist wheel

# Everything the dev loop needs, from the repo's own files: the package with its dev extra
# (ruff, mypy, maturin, and the test and docs extras), built with the bindings' test hooks.
install:
	MATURIN_PEP517_ARGS="--features test-hooks" $(PYTHON) -m pip install ".[dev]"

# The quick loop: rebuild the Rust core into the current environment (a virtualenv) in place.
dev:
	VIRTUAL_ENV="$$($(PYTHON) -c 'import sys; print(sys.prefix)')" $(PYTHON) -m maturin develop --release --features test-hooks

# The sdist, into dist/: what builds the wheel (Cargo.toml's `include`), not the tests or docs.
sdist:
	rm -f dist/egocomp-*.tar.gz
	$(PYTHON) -m maturin sdist --out dist

# The Linux wheel users install, into dist/, built from the sdist as an index's users would build
# it: abi3, stripped, and linked against glibc 2.17 by zig (ziglang from PyPI) so that its tag is
# manylinux2014 (manylinux_2_17); auditwheel then shows the tag, and the recipe fails unless that
# is the tag and the wheel needs no library beyond glibc's. Needs maturin, ziglang and auditwheel
# (all in the dev extra). maturin runs zig as `python3 -m ziglang`: $(PYTHON)'s directory goes
# first on PATH, so that python3 is the one with ziglang.
WHEEL_TARGET = $(CURDIR)/target/wheel
wheel: sdist
	rm -rf dist/egocomp-*.whl $(WHEEL_TARGET)/sdist && mkdir -p $(WHEEL_TARGET)/sdist
	# --touch: the sources get new times, so cargo never reuses an older build of the sdist.
	tar -xzf dist/egocomp-*.tar.gz --touch -C $(WHEEL_TARGET)/sdist
	cd $(WHEEL_TARGET)/sdist/egocomp-* && PATH="$$(dirname "$$($(PYTHON) -c 'import sys; print(sys.executable)')"):$$PATH" \
		CARGO_TARGET_DIR=$(WHEEL_TARGET) $(PYTHON) -m maturin build --release \
		--strip --compatibility manylinux2014 --zig --out $(CURDIR)/dist
	$(PYTHON) -m auditwheel show dist/egocomp-*-abi3-manylinux*_x86_64.whl | tee $(WHEEL_TARGET)/audit.txt
	grep -q '"manylinux_2_17_x86_64"' $(WHEEL_TARGET)/audit.txt
	! grep -q 'external shared libraries are required' $(WHEEL_TARGET)/audit.txt
	ls -l dist/egocomp-*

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
	$(SCRIPTS)/zizmor --offline --strict-collection --color never --config .github/zizmor.yml .github/workflows

# The quick loop, on the installed build as it is (no reinstall, no Rust build): the Python lint and
# every test not marked slow. make lint and make test run the rest.
check:
	$(PYTHON) -m ruff check $(PY_PATHS)
	$(PYTHON) -m ruff format --check $(PY_PATHS)
	$(PYTHON) -m mypy python/egocomp
	$(PYTHON) -m pytest -q -m "not slow"

# The site, from the installed package's docstrings; warnings are errors.
docs:
	$(PYTHON) -m sphinx -W --keep-going -b html docs docs/_build/html

# Regenerate docs/results/*.md (a few minutes; see docs/results/make_results.py --help).
results:
	$(PYTHON) docs/results/make_results.py

# Regenerate the docs' pictures: docs/_static/stabilize_sheet.png (the README's) and before_after.png.
figures:
	$(PYTHON) docs/make_figures.py

# The README's test command: installs the package with its extras, then runs every test.
test: install
	cargo test
	$(PYTHON) -m pytest
	$(PYTHON) -m pytest benches -q  # each benchmark once, as a smoke test
	cargo bench --bench core -- --test  # each Criterion bench once, as a smoke test
	$(MAKE) fuzz

# The portable kernels, which aarch64 and x86-64 CPUs without AVX2 run (EGOCOMP_SIMD=portable): the
# Rust suite, and every Python suite that reaches the core. Those of the lab, the metrics, the
# plots, the readers, the batches, recognition and the tooling, which reach it only through the
# same calls, run once, in make test.
PORTABLE_SKIP = lab real evaluation baselines benchmark confidence quality peers plot bags batch vidstab recognition hmax docs stubs
test-portable:
	EGOCOMP_SIMD=portable cargo test
	EGOCOMP_SIMD=portable $(PYTHON) -m pytest $(PORTABLE_SKIP:%=--ignore=tests/test_%.py)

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
