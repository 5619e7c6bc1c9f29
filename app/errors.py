"""The one error type for a user's mistake: it names the offending input key."""


class InputError(ValueError):
    """Bad input from the user (command line or scene), reported as one line, exit code 2.

    ``key`` is the scene key / option name without dashes (``dt_first``), so the command
    line can show ``--dt-first`` and a scene file ``dt_first``.
    """

    def __init__(self, key, message):
        super().__init__(message)
        self.key = key
        self.message = message

    def as_option(self):
        """The message as the command line shows it: ``--dt-first: must be positive``."""
        if not self.key:
            return self.message
        return f"--{self.key.replace('_', '-')}: {self.message}"


class SolveError(RuntimeError):
    """The linear solve failed or its answer does not satisfy the equations (exit code 1)."""
