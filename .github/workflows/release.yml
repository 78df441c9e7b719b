# The release: abi3 wheels for every platform robots use, and the sdist, each wheel installed and
# checked on its own platform, then published to PyPI by trusted publishing.
#
# It runs on GitHub's hosted runners (on a tag v*, or by hand from the Actions tab) and cannot run in
# the development environment, which has no runners: there `make lint` lints this file (zizmor) and
# `.ci/run` builds the Linux x86_64 wheel (linked for glibc 2.17 by zig rather than in the
# manylinux2014 container) and tests it in fresh virtualenvs without Rust, with the shared data.
#
# Each wheel is checked with `.ci/smoke.py` (the embedded sample only: the runners have no shared
# data) and `egocomp --version`. Publishing needs a trusted publisher on PyPI for this repository,
# workflow `release.yml` and environment `pypi`; a run by hand builds and checks but publishes only
# from a tag.
name: release

on:
  push:
    tags: ["v*"]
  workflow_dispatch:

permissions: {}

jobs:
  linux:
    name: linux ${{ matrix.target }} ${{ matrix.libc }}
    runs-on: ${{ matrix.runner }}
    permissions:
      contents: read
    strategy:
      fail-fast: false
      matrix:
        include:
          # glibc 2.17 and newer: Ubuntu 18.04+, Debian 10+, JetPack 4+, Raspberry Pi OS 64-bit.
          - { runner: ubuntu-24.04, target: x86_64, libc: manylinux2014 }
          - { runner: ubuntu-24.04-arm, target: aarch64, libc: manylinux2014 }
          # musl: Alpine and other musl-based images.
          - { runner: ubuntu-24.04, target: x86_64, libc: musllinux_1_2 }
          - { runner: ubuntu-24.04-arm, target: aarch64, libc: musllinux_1_2 }
    steps:
      - uses: actions/checkout@v6
        with:
          persist-credentials: false
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          manylinux: ${{ matrix.libc }}
          args: --release --strip --out dist
      - name: Check the wheel (glibc)
        if: ${{ matrix.libc == 'manylinux2014' }}
        run: |
          python3 -m venv /tmp/venv
          /tmp/venv/bin/pip install --only-binary :all: egocomp --no-index --find-links dist --no-deps
          /tmp/venv/bin/pip install --only-binary :all: egocomp --find-links dist
          /tmp/venv/bin/egocomp --version
          /tmp/venv/bin/python .ci/smoke.py
      - name: Check the wheel (musl, in Alpine)
        if: ${{ matrix.libc == 'musllinux_1_2' }}
        run: |
          docker run --rm -v "$PWD:/io" -w /io python:3.12-alpine sh -ec '
            python -m venv /tmp/venv
            /tmp/venv/bin/pip install --only-binary :all: egocomp --no-index --find-links dist --no-deps
            /tmp/venv/bin/pip install --only-binary :all: egocomp --find-links dist
            /tmp/venv/bin/egocomp --version
            /tmp/venv/bin/python .ci/smoke.py
          '
      - uses: actions/upload-artifact@v6
        with:
          name: wheel-linux-${{ matrix.target }}-${{ matrix.libc }}
          path: dist/*.whl

  macos:
    name: macos ${{ matrix.target }}
    runs-on: ${{ matrix.runner }}
    permissions:
      contents: read
    strategy:
      fail-fast: false
      matrix:
        include:
          - { runner: macos-15-intel, target: x86_64 }
          - { runner: macos-15, target: aarch64 }
    steps:
      - uses: actions/checkout@v6
        with:
          persist-credentials: false
      - uses: actions/setup-python@v6
        with:
          python-version: "3.10"
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: ${{ matrix.target }}
          args: --release --strip --out dist
      - name: Check the wheel
        run: |
          python -m venv /tmp/venv
          /tmp/venv/bin/pip install --only-binary :all: egocomp --no-index --find-links dist --no-deps
          /tmp/venv/bin/pip install --only-binary :all: egocomp --find-links dist
          /tmp/venv/bin/egocomp --version
          /tmp/venv/bin/python .ci/smoke.py
      - uses: actions/upload-artifact@v6
        with:
          name: wheel-macos-${{ matrix.target }}
          path: dist/*.whl

  windows:
    name: windows x86_64
    runs-on: windows-2025
    permissions:
      contents: read
    steps:
      - uses: actions/checkout@v6
        with:
          persist-credentials: false
      - uses: actions/setup-python@v6
        with:
          python-version: "3.10"
          architecture: x64
      - name: Build the wheel
        uses: PyO3/maturin-action@v1
        with:
          target: x64
          args: --release --strip --out dist
      - name: Check the wheel
        shell: bash
        run: |
          python -m venv venv
          venv/Scripts/pip install --only-binary :all: egocomp --no-index --find-links dist --no-deps
          venv/Scripts/pip install --only-binary :all: egocomp --find-links dist
          venv/Scripts/egocomp --version
          venv/Scripts/python .ci/smoke.py
      - uses: actions/upload-artifact@v6
        with:
          name: wheel-windows-x86_64
          path: dist/*.whl

  sdist:
    name: sdist
    runs-on: ubuntu-24.04
    permissions:
      contents: read
    steps:
      - uses: actions/checkout@v6
        with:
          persist-credentials: false
      - name: Build the sdist
        uses: PyO3/maturin-action@v1
        with:
          command: sdist
          args: --out dist
      - name: Check that it builds and installs (Rust from the runner)
        run: |
          python3 -m venv /tmp/venv
          /tmp/venv/bin/pip install dist/*.tar.gz
          /tmp/venv/bin/egocomp --version
          /tmp/venv/bin/python .ci/smoke.py
      - uses: actions/upload-artifact@v6
        with:
          name: sdist
          path: dist/*.tar.gz

  publish:
    name: publish to PyPI
    needs: [linux, macos, windows, sdist]
    if: ${{ startsWith(github.ref, 'refs/tags/v') }}
    runs-on: ubuntu-24.04
    environment:
      name: pypi
      url: https://pypi.org/project/egocomp/
    permissions:
      id-token: write # trusted publishing: PyPI takes the run's OIDC token, no stored secret
    steps:
      - uses: actions/download-artifact@v7
        with:
          path: dist
          merge-multiple: true
      - uses: pypa/gh-action-pypi-publish@release/v1
