"""Commands of this group are registered here (work in progress)."""


def register(app) -> None:
    """Add this module's commands to the typer app."""
