"""The ``hil`` subcommands, one verb per module (as ros2bag's ``verb/`` modules).

Each module ``hil/commands/<verb>.py`` has ``add_arguments(parser)`` and
``run(args) -> int``, and a module docstring whose first line is the command's help.
`hil.cli` keeps only the top parser, the list of these modules and ``main``. The
options several commands share (``--detector``, ``--policy``, ``--device``,
``--zenoh-config``, ``--json``...) are declared once, in `hil.commands.options`.
Keep these modules light to import: heavy imports belong inside ``run``.
"""
