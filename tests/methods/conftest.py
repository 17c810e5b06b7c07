"""Methods fixtures: one torch thread for the tests that train or roll out."""

from tests.fixtures.policies import one_torch_thread  # noqa: F401 (fixture)
