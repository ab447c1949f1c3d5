"""Reorder a generated kernel's straight-line body for fewer live values (so fewer register spills).

CasADi emits each output's operations depth-first in output order, so a value shared by many outputs (a
rotation entry, a gain) lives from the first to the last: the accel update of the 9-state model had up to
105 values alive at once against the Cortex-M4F's 32 float registers, and a third of its instructions were
spills and reloads. gcc -Os keeps the source order, so the order is chosen here: greedy list schedules
that run, of the operations whose operands are ready, the one that ends the most live values (ties broken
in a few ways), with each load or constant emitted just before its first use; the schedule kept is the
one, CasADi's own included, with the least live values beyond REGISTERS summed over the body. Only the
order changes: every operation has the same operands, so the results are the same bit for bit.
"""
from __future__ import annotations

import heapq
import re
from dataclasses import dataclass

_VAR = re.compile(r"\b([ar]\d+)\b")
_STATEMENT = re.compile(r"  ([A-Za-z_]\w*(?:\[\d+\])?)=(.*);")
# Of the M4F's 32 single-precision registers, those the pressure count lets values have (gcc needs some
# for temporaries). Measured: 24 and 26 choose the same schedules; 28-32 chose a predict_g one 15
# instructions worse.
REGISTERS = 24


@dataclass
class _Dag:
    """The body in single assignment: node k is statement k, its operands the nodes whose values it reads."""
    lhs: list[str]
    template: list[str]  # the right-hand side with operand i as {i}
    operands: list[list[int]]
    users: list[list[int]]
    leaf: list[bool]     # a load or constant: no operand, emitted at its first use
    defines: list[bool]  # a value (else a store to an output)


def _dag(statements: list[tuple[int, str, str]]) -> _Dag:
    current, lhs_, templates, operands_ = {}, [], [], []
    for _, lhs, rhs in statements:
        operands = []

        def value(m, operands=operands):
            operands.append(current[m.group(1)])
            return "{%d}" % (len(operands) - 1)
        templates.append(_VAR.sub(value, rhs))
        operands_.append(operands)
        lhs_.append(lhs)
        if _VAR.fullmatch(lhs):
            current[lhs] = len(lhs_) - 1
    users = [[] for _ in lhs_]
    for k, operands in enumerate(operands_):
        for o in set(operands):
            users[o].append(k)
    return _Dag(lhs_, templates, operands_, users, [not o for o in operands_],
                [_VAR.fullmatch(lhs) is not None for lhs in lhs_])


def _greedy(dag: _Dag, tiebreak) -> list[int]:
    """A list schedule: the ready operation with the best (gain, tiebreak), its leaves just before it."""
    n = len(dag.lhs)
    pending = [len(u) for u in dag.users]
    wait = [len({o for o in operands if not dag.leaf[o]}) for operands in dag.operands]
    done = [False] * n
    order, ready, stamp = [], [k for k in range(n) if not dag.leaf[k] and wait[k] == 0], {}

    def gain(k):  # live values this operation ends, minus those it starts
        operands = set(dag.operands[k])
        ends = sum(1 for o in operands if pending[o] == 1)
        starts = sum(1 for o in operands if dag.leaf[o] and not done[o])
        return ends - starts - (1 if dag.defines[k] and dag.users[k] else 0)
    while ready:
        best = max(ready, key=lambda k: (gain(k), tiebreak(dag, k, stamp, pending, wait)))
        ready.remove(best)
        for o in sorted(set(dag.operands[best])):
            if dag.leaf[o] and not done[o]:
                done[o] = True
                order.append(o)
        done[best] = True
        order.append(best)
        for o in set(dag.operands[best]):
            pending[o] -= 1
        for u in dag.users[best]:
            wait[u] -= 1
            if wait[u] == 0:
                ready.append(u)
                stamp[u] = len(order)
    return order


def _nearly_done(dag, k, pending):  # how near this operation brings its operands to their last use
    return sum(1.0 / pending[o] for o in set(dag.operands[k]) if not dag.leaf[o])


def _closes(dag, k, wait):  # how near this value brings its nearest user to ready (0: the last operand)
    return -min((wait[u] for u in dag.users[k]), default=0)


_TIEBREAKS = (
    lambda dag, k, stamp, pending, wait: -k,  # CasADi's order
    lambda dag, k, stamp, pending, wait: stamp.get(k, 0),  # the latest ready
    lambda dag, k, stamp, pending, wait: (_nearly_done(dag, k, pending), -k),
    lambda dag, k, stamp, pending, wait: (_nearly_done(dag, k, pending), stamp.get(k, 0)),
    lambda dag, k, stamp, pending, wait: (_closes(dag, k, wait), -k),
    lambda dag, k, stamp, pending, wait: (_closes(dag, k, wait), stamp.get(k, 0)),
    lambda dag, k, stamp, pending, wait: (_closes(dag, k, wait), _nearly_done(dag, k, pending), -k),
)


def _spill_pressure(dag: _Dag, order: list[int]) -> int:
    """The sum, over the statements, of the live values beyond REGISTERS."""
    last = {}
    for n, k in enumerate(order):
        for o in dag.operands[k]:
            last[o] = n
    live = total = 0
    for n, k in enumerate(order):
        live -= sum(1 for o in set(dag.operands[k]) if last[o] == n)
        live += k in last
        total += max(0, live - REGISTERS)
    return total


def _emit(dag: _Dag, order: list[int]) -> tuple[list[str], list[str]]:
    """The statements in order, each value named anew (a dead value's name reused, smallest first), and
    the names used."""
    names, out, free = {}, [], []
    remaining = [len(u) for u in dag.users]
    for k in order:
        rhs = dag.template[k].format(*(names[o] for o in dag.operands[k]))
        for o in set(dag.operands[k]):
            remaining[o] -= 1
            if remaining[o] == 0:
                heapq.heappush(free, names[o])
        if dag.defines[k]:
            names[k] = heapq.heappop(free) if free else f"a{len(names):03d}"
            out.append(f"  {names[k]}={rhs};")
        else:
            out.append(f"  {dag.lhs[k]}={rhs};")
    return out, sorted(set(names.values()))


def schedule(body: str) -> str:
    """body: declarations, then one assignment a line ('  a12=(a3*x[4]);', '  x_out[0]=a12;')."""
    lines = body.split("\n")
    statements = [(n, m.group(1), m.group(2)) for n, line in enumerate(lines) if (m := _STATEMENT.fullmatch(line))]
    if not statements:
        return body
    # Only straight-line assignments can be reordered; anything else would be dropped, so refuse it.
    if len(statements) != statements[-1][0] - statements[0][0] + 1:
        raise ValueError("schedule: a line other than an assignment inside the kernel body")
    dag = _dag(statements)
    if any(dag.leaf[k] and not dag.defines[k] for k in range(len(dag.lhs))):
        raise ValueError("schedule: an output stored from a constant (its store would have no operand to follow)")
    original = [k for k in range(len(dag.lhs)) if not dag.leaf[k] or dag.users[k]]
    candidates = [original] + [_greedy(dag, t) for t in _TIEBREAKS]
    order = min(candidates, key=lambda c: _spill_pressure(dag, c))  # the first of equals: CasADi's own
    assert sorted(order) == original, "unscheduled statements"
    out, used = _emit(dag, order)
    decl = [f"  casadi_real {', '.join(used[i:i + 12])};" for i in range(0, len(used), 12)]
    head = [line for line in lines[:statements[0][0]] if not line.startswith("  casadi_real ")]
    return "\n".join(head + decl + out + lines[statements[-1][0] + 1:])
