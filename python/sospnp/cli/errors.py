"""The two ways a command ends early, and their exit codes (docs/cli.md, "Exit codes")."""

from __future__ import annotations

#: Exit codes of the ``sospnp`` command.
EXIT_OK = 0
EXIT_FAILURE = 1  # the command was right but could not finish: a write failed, no pose found
EXIT_USAGE = 2  # the command line or an input file is wrong (argparse uses 2 as well)
EXIT_INTERRUPTED = 130  # Ctrl-C (128 + SIGINT, as the shell reports it)
EXIT_BROKEN_PIPE = 141  # stdout closed early (128 + SIGPIPE)


class CliError(Exception):
    """An error reported as ``sospnp: error: MESSAGE`` and exit code ``code``; the message names
    the file or the flag."""

    code = EXIT_FAILURE

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code


class UsageError(CliError):
    """A wrong flag or input file: exit code 2."""

    code = EXIT_USAGE


class Failure(CliError):
    """The command could not finish (a write failed, a solve found no pose): exit code 1."""

    code = EXIT_FAILURE
