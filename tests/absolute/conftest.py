import pytest

from tests.support.maps import make_map


@pytest.fixture(scope="session")
def orb_map(panorama, small_camera):
    return make_map(panorama, small_camera, [22.5 * i for i in range(16)])
