"""Test and demo images rendered in code from real photographs."""
