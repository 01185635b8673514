"""Helpers shared by the tests (import these; conftest.py only holds fixtures)."""
