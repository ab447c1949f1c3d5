"""hoverfuse.pyref: the independent Python reference and the application built on it.

Subpackages, one concern each, and the flow through them::

    datasets/    ASL/EuRoC folders in, TUM trajectories out            (numpy, OpenCV, PyYAML)
        |
    vision/      spectral-feature visual yaw: camera, phase correlation,
        |        levelling, keyframes, Algorithm 1                      (numpy, OpenCV)
    reference/   the independent EKF: hand-derived Jacobians, numpy only
        |
    app/         `hoverfuse run` (Algorithm 2), `demo`, the CLI; the only place that
        |        drives the generated C (firmware_c) or calls codegen
    evaluation/  the paper's metrics, reports and figures
    sim/         trajectories, rendered floor, simulated ASL sequences (test and demo input)

``reference`` and ``vision`` are what the cross-checks compare the C against, so they never import
``hoverfuse.model``, ``hoverfuse.codegen``, ``hoverfuse.firmware_c`` or CasADi
(tests/repo/test_repo_independence.py enforces it).
"""
