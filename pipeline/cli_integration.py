"""`whirl` subcommands of the time-integration area (accuracy report, stability table)."""


def register(sub) -> None:
    """Add this area's subcommands to the `whirl` parser's subparsers `sub`."""
