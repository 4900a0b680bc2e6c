"""The ``hullmocap`` command line (docs/cli.md): thin subcommands that parse arguments and call
the library; ``main`` the group, ``run``/``calibrate``/``report`` the commands by topic."""

from .main import main

__all__ = ["main"]
