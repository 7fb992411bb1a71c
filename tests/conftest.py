"""Test configuration: property tests are derandomized under CI (CI=true) so that a
submission's result does not depend on the draw; locally they explore new examples."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def quick_study(tmp_path_factory):
    """A study directory of real short runs (`monopod.reporting.study_fixture`), made once
    per session for the report's tests; tests copy it before changing it."""
    from monopod.reporting.study_fixture import make_study

    return make_study(tmp_path_factory.mktemp("study") / "quick", seconds=8.0,
                      fig5_seconds=6.0)
