"""Errors for people: every problem with input is a `TellsimError` whose message names the file,
the key and what is wrong. The CLI prints the message on one line and exits with status 2."""


class TellsimError(ValueError):
    """A problem with the user's input (file, configuration key, command-line value)."""
