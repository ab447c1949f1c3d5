"""The independent reference filter: numpy only, every Jacobian derived by hand.

Independence rule: nothing here imports ``hoverfuse.model``, ``hoverfuse.codegen``,
``hoverfuse.firmware_c`` or CasADi. The generated C is cross-checked against this code, and a check
that shared code with what it checks would prove nothing. tests/repo/test_repo_independence.py enforces it.
"""
