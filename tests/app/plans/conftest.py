"""The API tests' app settings (temporary folders, simulated clock), for plan tests too."""

from tests.app.api.conftest import settings  # noqa: F401  (a fixture)
