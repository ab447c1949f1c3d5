"""The comment block above each generated kernel: what its C parameters carry, and what it costs.

Like the Args/Outputs blocks and "Total ops" of PX4 EKF2's generated headers: a reader of hf_kernels.h
sees which model quantities each packed pointer holds without opening the model, and a change in a
kernel's cost shows in the review diff of the checked-in C. The count is taken from the final C body
(after the reciprocals are shared), one operation per CasADi assignment.
"""
from __future__ import annotations

import re
from collections import Counter

# A parameter as the kernel comment lists it: its C name and the model quantities packed in it, in
# order, each with its number of elements.
Parameter = tuple[str, list[tuple[str, int]]]

_OPERAND = r"(?:[A-Za-z_]\w*(?:\[\d+\])?|(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?f?)"
_COPY = re.compile(rf"{_OPERAND}")
_BINARY = re.compile(rf"\({_OPERAND}(<=|>=|==|!=|&&|\|\||[-+*/<>]){_OPERAND}\)")
_UNARY = re.compile(rf"\(([-!]){_OPERAND}\)")
_SELECT = re.compile(rf"\({_OPERAND}\?{_OPERAND}:{_OPERAND}\)")
_CALL = re.compile(rf"(\w+)\({_OPERAND}(?:,{_OPERAND})*\)")
_ASSIGNMENT = re.compile(r"  [A-Za-z_]\w*(?:\[\d+\])?=(.*);")


def operation(rhs: str) -> str | None:
    """The operation one generated assignment performs ('*', 'neg', 'sqrtf', ...), None for a copy."""
    if _COPY.fullmatch(rhs):
        return None
    for pattern, name in ((_BINARY, None), (_UNARY, None), (_SELECT, "?:"), (_CALL, None)):
        if (m := pattern.fullmatch(rhs)):
            op = name or m.group(1)
            return {"-": "neg"}.get(op, op) if pattern is _UNARY else op
    raise ValueError(f"unrecognized generated expression {rhs!r}")


def operation_counts(body: str) -> Counter:
    ops = (operation(m.group(1)) for line in body.splitlines() if (m := _ASSIGNMENT.fullmatch(line)))
    return Counter(op for op in ops if op is not None)


def _parameter_lines(parameters: list[Parameter]) -> list[str]:
    lines = []
    for name, parts in parameters:
        if len(parts) == 1 and parts[0][0] == name:
            lines.append(f" *     {name}" + (f"[{parts[0][1]}]" if parts[0][1] > 1 else ""))
        else:
            packed = ", ".join(f"{part}[{n}]" if n > 1 else part for part, n in parts)
            lines.append(f" *     {name}[{sum(n for _, n in parts)}]: {packed}")
    return lines


def kernel_comment(name: str, args: list[Parameter], outputs: list[Parameter], body: str) -> str:
    counts = operation_counts(body)
    detail = ", ".join(f"{n} {op}" for op, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
    return "\n".join(["/*", f" * {name}", " *", " * Args:", *_parameter_lines(args), " *", " * Outputs:",
                      *_parameter_lines(outputs), " *", f" * Operations: {sum(counts.values())} ({detail})",
                      " */"]) + "\n"


def _body(code: str, name: str) -> str:
    start = code.index(f"CASADI_SYMBOL_EXPORT void {name}(")
    return code[start:code.index("\n}\n", start)]


def annotate(code: str, header: str, kernels: dict[str, tuple[list[Parameter], list[Parameter]]]
             ) -> tuple[str, str]:
    """Put each kernel's comment before its definition (instead of CasADi's one-line signature comment)
    and before its declaration. kernels: {C name: (args, outputs)}."""
    for name, (args, outputs) in kernels.items():
        comment = kernel_comment(name, args, outputs, _body(code, name))
        code, found = re.subn(rf"/\* {name}:\(.*?\) \*/\n(?=CASADI_SYMBOL_EXPORT void {name}\()",
                              lambda _: comment, code)
        header, declared = re.subn(rf"^(?=void {name}\()", lambda _: "\n" + comment, header, flags=re.M)
        if found != 1 or declared != 1:
            raise ValueError(f"{name}: expected one definition and one declaration to annotate")
    return code, header
