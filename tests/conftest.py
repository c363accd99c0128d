"""Test configuration: hypothesis runs derandomised under CI, so a CI run is reproducible.

The property tests must hold for every draw, not only for CI's: check a change with
``python -m pytest --hypothesis-seed N`` for a few seeds, with and without ``CI`` set.
"""

from __future__ import annotations

import os

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
