"""Test configuration: property tests are derandomized under CI (CI=true) so that a
submission's result does not depend on the draw; locally they explore new examples."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
