"""Test-session set-up shared by every test module."""

import os

from hypothesis import settings

# Tests must not write JAX's persistent compilation cache into the user's home.
os.environ.setdefault("RECONFIG_CACHE_DIR", "off")

# CI (CI=true) replays the same examples every run, so a red CI is always reproducible;
# local runs keep exploring new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
