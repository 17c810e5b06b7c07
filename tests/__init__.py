"""Test suite.

Importing this package (pytest does it before it imports ``tests/conftest.py``) points the HF clients at the
local test Hub and at temporary caches, before any conftest or test module imports an HF library: see
``tests/fixtures/hub.py``.
"""

import pytest

pytest.register_assert_rewrite("tests.fixtures")  # imported here, registered as a plugin by conftest later

import tests.fixtures.hub  # noqa: E402, F401
