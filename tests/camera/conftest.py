"""The camera tests' browser: the same fixture as tests/browser's."""

from tests.browser.conftest import browser  # noqa: F401
