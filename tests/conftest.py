"""Shared test configuration: hypothesis profiles and a headless matplotlib backend.

Profiles (select with the environment variable HYPOTHESIS_PROFILE):

``ci``
    deterministic (``derandomize=True``: the same examples on every run), a modest number of
    examples, no per-example deadline (the first call of a numba function compiles or loads
    its cache), and ``print_blob=True`` so a failure prints the blob that reproduces it.
``dev``
    random examples (a new draw every run, failures are replayed from the local example
    database), more examples, no deadline.

Without HYPOTHESIS_PROFILE the profile is ``ci`` when the CI environment variable is set and
``dev`` otherwise.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")  # before anything imports pyplot: tests never open a window

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci",
    derandomize=True,
    max_examples=40,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "dev",
    max_examples=100,
    deadline=None,
    print_blob=True,
)

_default_profile = "ci" if os.environ.get("CI") else "dev"
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", _default_profile))
