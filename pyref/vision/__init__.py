"""The spectral-feature visual yaw (paper Section 3, Algorithm 1) and its improved mode.

Camera model and mounting, phase correlation, IMU levelling, keyframe registration, the per-frame yaw.
Like ``reference``, this is what the C is checked against, so it imports no model, codegen, C binding
or CasADi (tests/repo/test_repo_independence.py).
"""
