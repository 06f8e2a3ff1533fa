"""Typed errors: every user mistake surfaces as one of these, never as a bare traceback."""


class SwerveError(Exception):
    """Base class of every error Swerve raises on purpose."""


class InvalidParameter(SwerveError, ValueError):
    """A parameter is outside the range the mathematics or the hardware allows."""


class SolverError(SwerveError, RuntimeError):
    """A solver could not produce a value function (it did not converge in its bounds)."""


class MessageError(SwerveError, ValueError):
    """Bytes that are not a valid Swerve message of the expected type."""
