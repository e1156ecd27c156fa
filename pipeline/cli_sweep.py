"""`whirl` subcommands of the sweep area (sweep, query, rerun)."""


def register(sub) -> None:
    """Add this area's subcommands to the `whirl` parser's subparsers `sub`."""
