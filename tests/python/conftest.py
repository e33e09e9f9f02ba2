import os

import pytest
from hypothesis import HealthCheck, settings

import flatfall

settings.register_profile(
    "default", deadline=None, max_examples=200, suppress_health_check=[HealthCheck.too_slow]
)
# CI: reproducible examples, and a few more of them.
settings.register_profile(
    "ci",
    deadline=None,
    max_examples=400,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
# Long runs before a release: FLATFALL_HYPOTHESIS=stress pytest tests/python
settings.register_profile(
    "stress", deadline=None, max_examples=5000, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(
    os.environ.get("FLATFALL_HYPOTHESIS") or ("ci" if os.environ.get("CI") else "default")
)


@pytest.fixture(scope="session")
def laptop() -> flatfall.Device:
    return flatfall.Device.paper_laptop()
