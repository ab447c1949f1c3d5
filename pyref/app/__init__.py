"""The application: ``hoverfuse run`` (Algorithm 2), ``demo`` and the one CLI.

It sits apart from the reference because it is the one part of pyref that drives the generated C
(``hoverfuse.firmware_c``) and calls codegen; everything below it stays independent of those.
"""
