"""The client tests (a package, so that its module names, e.g. test_models, do not collide with
tests/service/ under pytest's default import mode)."""
