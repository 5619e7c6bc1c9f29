"""The one error type for a user's mistake: it names the offending input key; and the range
of the numbers that input may hold."""

LARGEST = 1e100  # the largest number an option takes: the system's entries stay finite
# The smallest length, time, element size or coefficient scale an option takes (options
# with ``smallest``, and the element sizes made from them). Below it the arithmetic of the
# discretization and of the guards leaves the double range: with a wave speed up to
# LARGEST, a^2 (h_x^-2 + h_y^-2) stays below 1e281 (the finite range ends at 1.8e308; at
# h = 1e-154 h^-2 alone overflows), the projection term's beta_3 h_t^6 stays above 1e-246
# (normal doubles end at 2.2e-308; at h_t = 2.5e-52 it is lost), a cell's measure
# h_x h_y h_t above 1e-120.
SMALLEST = 1e-40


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


class OutputError(RuntimeError):
    """An output could not be written while the run went on (a full disk, an HDF5 error, a
    name taken meanwhile): one line naming the option and the file, exit code 1, and
    nothing of the run left. Picklable, so that every rank can raise the same one."""

    def __init__(self, key, path, reason):
        super().__init__(f"--{key.replace('_', '-')}: {shown(path)} could not be written: "
                         f"{reason}")
        self.key, self.path, self.reason = key, str(path), reason

    def __reduce__(self):
        return OutputError, (self.key, self.path, self.reason)


def shown(path, width=100):
    """A path as a message shows it: quoted, its middle cut out if it is very long."""
    text = str(path)
    if len(text) > width:
        text = f"{text[:width // 2 - 2]}...{text[-(width // 2 - 2):]}"
    return repr(text)
