"""viscompass: which way a robot faces, from camera images alone."""

__version__ = "0.1.0"

__all__ = ["__version__"]
