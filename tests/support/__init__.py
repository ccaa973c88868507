"""Helpers shared by the test modules (never a test module itself: no ``test_*`` here)."""
