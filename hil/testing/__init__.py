"""Test support for benches under pytest: network namespaces and scenario runs (used by hil.pytest_plugin)."""
