"""The one error type for a user's mistake: it names the offending input key."""


class InputError(ValueError):
    """Bad input from the user (command line or scene), reported as one line, exit code 2.

    ``key`` is the scene key / option name without dashes (``dt_first``), so the command
    line can show ``--dt-first`` and a scene file ``dt_first``.
    """

    def __init__(self, key, message, scene=None):
        super().__init__(message)
        self.key = key
        self.message = message
        self.scene = scene

    def as_option(self):
        """The message as the user wrote the value: ``--dt-first: must be positive``, or
        ``dt_first (scene fig7): must be positive`` for a value from a scene file."""
        if not self.key:
            return self.message
        if self.scene:
            return f"{self.key} (scene {self.scene}): {self.message}"
        return f"--{self.key.replace('_', '-')}: {self.message}"


class SolveError(RuntimeError):
    """The linear solve failed or its answer does not satisfy the equations (exit code 1)."""
