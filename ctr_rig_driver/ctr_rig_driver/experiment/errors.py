"""The ways an experiment ends early, each one line for the user."""

__all__ = ['UsageError', 'SystemFault', 'Interrupted', 'EXIT_FAILED', 'EXIT_USAGE',
           'EXIT_INTERRUPTED']

EXIT_FAILED = 1        # the system failed: a node exited, the rig does not answer
EXIT_USAGE = 2         # the command line cannot be run
EXIT_INTERRUPTED = 130  # SIGINT or SIGTERM


class UsageError(Exception):
    """A user error; ``str()`` is the one-line message."""


class SystemFault(Exception):
    """The system failed (a node died, the rig does not answer); ``str()`` is one line."""


class Interrupted(Exception):
    """SIGINT/SIGTERM during the run."""
