"""Exception types shared across the package."""


class UserError(Exception):
    """A problem the user can fix (bad file, bad option, unreachable backend): one line, exit code 2."""
