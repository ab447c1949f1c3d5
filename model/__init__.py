"""The filter's mathematics, written once, symbolically (CasADi SX).

Each function is named after the equation of Araguás et al. (2014) it implements. ``ekf`` assembles
them into whole EKF steps, which ``hoverfuse.codegen`` turns into C. Nothing here is numeric.
"""
