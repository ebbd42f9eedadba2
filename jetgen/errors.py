"""Errors that the command line turns into a one-line message and exit code."""


class JetgenError(Exception):
    """Bad usage or bad input: the CLI prints the message and exits with 2."""

    exit_code = 2


class ToleranceError(JetgenError):
    """A comparison fell outside its tolerance: exit code 1."""

    exit_code = 1
