import pytest

from hil.world import drop_all_worlds


@pytest.fixture(autouse=True)
def _fresh_worlds():
    """Every test starts with no simulated buses in the process."""
    drop_all_worlds()
    yield
    drop_all_worlds()
