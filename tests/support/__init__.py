"""Helpers shared by the test folders (on the path through pytest.ini's `pythonpath`)."""
