"""The flight-controller C filter: hand-written runtime (hf_ekf.c) around generated kernels.

``binding`` builds it with gcc into a shared library and wraps it with ctypes, for the tests and for
``hoverfuse run --backend c``.
"""
