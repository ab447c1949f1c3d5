"""Make CasADi's C really single precision, and drop what the runtime never needs.

CasADi's ``casadi_real=float`` only changes a typedef: literals such as ``2.`` stay double and
``sqrt``/``sin`` stay the double libm calls, so a Cortex-M4F would do soft double math. This pass
rewrites each floating literal with an ``f`` suffix and each libm call to its ``f`` variant.
"""
import re

_LIBM = ("sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "exp", "log", "pow",
         "fabs", "floor", "ceil", "fmin", "fmax", "tanh", "sinh", "cosh")
_LIBM_CALL = re.compile(r"\b(" + "|".join(_LIBM) + r")\(")
# A floating literal: digits with a point and/or an exponent, not part of an identifier.
_FLOAT_LITERAL = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")


def to_float(code: str) -> str:
    """Single-precision literals and libm calls, line by line, leaving comments alone."""
    out = []
    for line in code.splitlines(keepends=True):
        stripped = line.lstrip()
        if stripped.startswith(("/*", "*", "//", "#")):
            out.append(line)
            continue
        line = _FLOAT_LITERAL.sub(lambda m: m.group(1) + "f", line)
        out.append(_LIBM_CALL.sub(lambda m: m.group(1) + "f(", line))
    return "".join(out)


def drop_null_checks(code: str) -> str:
    """The runtime always passes every argument and result, so CasADi's per-access NULL tests are dead
    weight on an MCU (a compare and branch per scalar read)."""
    code = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", code)
    return re.sub(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)", r"\2", code)
