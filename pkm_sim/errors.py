"""Exception classes of the model, exported by :mod:`pkm_sim`.

Every message names the parameter (or chain), the offending value and what is
valid, so a user can act on it without reading the code.
"""


class ConfigError(ValueError):
    """A robot description or parameter file is invalid (file, key, value, valid range)."""


class UnreachablePoseError(ValueError):
    """Inverse kinematics has no real solution for a chain at the requested pose."""


class ConvergenceError(RuntimeError):
    """A Newton iteration (forward kinematics, DAE step) did not converge."""


class SingularConfigurationError(RuntimeError):
    """A matrix that must be inverted is exactly singular (e.g. G_kc at det(A) = 0)."""
