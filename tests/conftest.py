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


# numba's compile notices are tested by these modules; elsewhere a cold cache (after an
# edit) would add lines to a command's stderr that a test counts
_NOTICE_MODULES = ("test_compiling", "test_cli_compile", "test_cli_feedback")


@pytest.fixture(autouse=True)
def _quiet_compile_notices(request, monkeypatch):
    if request.module.__name__.rsplit(".", 1)[-1] not in _NOTICE_MODULES:
        monkeypatch.setenv("MONOPOD_COMPILE_NOTICE", "0")
