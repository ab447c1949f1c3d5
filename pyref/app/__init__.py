"""The application: ``hoverfuse run`` (Algorithm 2), ``demo`` and the one CLI.

It sits apart from the reference because it is the one part of pyref that drives the generated C
(``hoverfuse.firmware_c``) and calls codegen; everything below it stays independent of those.

``hoverfuse run`` goes one way, and no module imports one above it (tests/repo/test_repo_app_imports.py):

- ``cli.py``: argparse, one subcommand per job (``SUBCOMMANDS``);
- ``run_command.py``: the ``run`` subcommand: flags -> ``RunConfig``, one sequence, a ROS bag or many
  sequences in ``--jobs`` processes;
- ``fusion.py``: ``RunConfig``, the fusion loop over one sequence and ``run()``, its summary.json;
- below the loop: ``estimators.py`` (every filter model x backend, their settings, the visual yaw),
  ``track.py`` with ``steppers.py`` / ``c_steppers.py`` (one filter's calls and per-sample record),
  ``heading_weight.py`` (the visual yaw's σ in a heading update);
- ``outputs.py``: the files a run writes and the estimates.csv columns.

``demo.py`` is the ``demo`` subcommand: it simulates, runs through ``fusion.run``, evaluates and builds
the C example.
"""
