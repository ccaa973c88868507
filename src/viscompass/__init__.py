"""viscompass: which way a robot faces, from camera images alone."""

# first, before any module imports cv2: OpenCV reads its pixel cap once, at import
from . import inputs as _inputs  # noqa: F401

__version__ = "0.1.0"

__all__ = ["__version__"]
