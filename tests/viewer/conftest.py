"""The 3D-view tests that need a whole pendant share the browser tests' server fixture: a real
``armpendant serve --serial sim`` with the 3D view on (its teardown fails on a logged traceback).
"""

from tests.browser.conftest import pendant  # noqa: F401
