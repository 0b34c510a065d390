"""The two ThinkBot modules: ``completer`` (instruction completion) and ``localizer``."""
