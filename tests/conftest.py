import pytest

from jetgen import systems


@pytest.fixture(params=systems.names())
def any_system(request):
    """Every system jetgen ships."""
    return systems.get(request.param)
