"""The browser dashboard served under /ui/ (issue 15): ``router`` holds its pages, its static
files and the ``/`` redirect; the app factory includes it with one ``app.include_router``."""
from .pages import router

__all__ = ["router"]
