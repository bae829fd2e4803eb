"""chatsearch: tell a search robot, in plain language, where to look."""

__version__ = "0.3.0"
