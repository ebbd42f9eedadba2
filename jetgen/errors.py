"""Errors that the command line turns into a one-line message and exit code."""


class JetgenError(Exception):
    """Bad usage or bad input: the CLI prints the message and exits with 2."""

    exit_code = 2


class ToleranceError(JetgenError):
    """A comparison fell outside its tolerance: exit code 1."""

    exit_code = 1


def compiler_message(output: str, limit: int = 240) -> str:
    """The line of a compiler's output that says what failed (its first ': error:' line, else
    the linker's first undefined reference, else its first line), shortened to ``limit``
    characters: one line for a one-line message."""
    lines = [line.strip() for line in output.splitlines() if line.strip()]
    said = [line for line in lines if ": error:" in line or ": fatal error:" in line]
    linker = [line for line in lines if "undefined reference" in line]
    line = (said or linker or lines or ["(no output)"])[0]
    return line if len(line) <= limit else line[: limit - 3] + "..."
