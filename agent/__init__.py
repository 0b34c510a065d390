"""The ThinkBot agent: episode loop, mapper, navigation, evaluation and the CLI."""
