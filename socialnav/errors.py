"""The base of the application's errors: ``cli.main`` prints each as one line, exit status 2
(docs/architecture.md, "Conventions")."""

__all__ = ["SocialnavError"]


class SocialnavError(Exception):
    """An error of the application meant for the user: one line, no traceback."""
