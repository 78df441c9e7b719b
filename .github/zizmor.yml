# zizmor's configuration (make lint). The release workflow's actions are those of GitHub, PyO3 and
# PyPA, pinned to their major versions; the commit hashes of those tags cannot be looked up from
# the development environment, which reaches no GitHub, so a hash pin would be a guess.
rules:
  unpinned-uses:
    config:
      policies:
        "actions/*": ref-pin
        "PyO3/maturin-action": ref-pin
        "pypa/gh-action-pypi-publish": ref-pin
