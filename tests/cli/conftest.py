"""Fixtures of every command-line test module: ``cli`` (run a command in-process) and ``cube_npz``.

They are defined in :mod:`clihelpers` (beside the helpers they use) and made visible here, so the
test modules take them as arguments without importing them.
"""

from clihelpers import cli, cube_npz  # noqa: F401  (fixtures, found by pytest in this namespace)
