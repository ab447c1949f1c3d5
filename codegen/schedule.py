"""Reorder a generated kernel's straight-line body for fewer live values (so fewer register spills).

CasADi emits each output's operations depth-first in output order, so a value shared by many outputs (a
rotation entry, a gain) lives from the first to the last, and the accel update of the 9-state model had
up to 105 values alive at once against the Cortex-M4F's 32 float registers: a third of its instructions
were spills and reloads. gcc -Os keeps the source order, so the order is chosen here: a greedy list
schedule that runs, of the operations whose operands are ready, the one that ends the most live values
(ties: CasADi's order), with each load or constant emitted just before its first use. Only the order
changes: every operation has the same operands, so the results are the same bit for bit.
"""
from __future__ import annotations

import heapq
import re

_VAR = re.compile(r"\b([ar]\d+)\b")
REGISTERS = 24  # of the M4F's 32 single-precision registers, those free for values (a few hold temporaries)
_STATEMENT = re.compile(r"  ([A-Za-z_]\w*(?:\[\d+\])?)=(.*);")


def schedule(body: str) -> str:
    """body: declarations, then one assignment a line ('  a12=(a3*x[4]);', '  x_out[0]=a12;')."""
    lines = body.split("\n")
    statements = [(n, m.group(1), m.group(2)) for n, line in enumerate(lines) if (m := _STATEMENT.fullmatch(line))]
    if not statements:
        return body
    # single assignment: value v<k> for each definition; operands refer to the definition in force
    current, nodes = {}, []  # nodes: (lhs value or output, rhs with operands as {k}, operand values)
    for _, lhs, rhs in statements:
        operands = []

        def value(m):
            operands.append(current[m.group(1)])
            return "{%d}" % (len(operands) - 1)
        template = _VAR.sub(value, rhs)
        k = len(nodes)
        nodes.append((lhs, template, operands))
        if _VAR.fullmatch(lhs):
            current[lhs] = k
    users = [[] for _ in nodes]
    for k, (_, _, operands) in enumerate(nodes):
        for o in set(operands):
            users[o].append(k)
    leaf = [not operands for _, _, operands in nodes]  # loads and constants: emitted at first use
    defines = [_VAR.fullmatch(lhs) is not None for lhs, _, _ in nodes]
    waiting = [len({o for o in operands if not leaf[o]}) for _, _, operands in nodes]

    def greedy(tiebreak):
        pending = [len(u) for u in users]
        wait = list(waiting)
        done = [False] * len(nodes)
        order, ready, stamp = [], [k for k in range(len(nodes)) if not leaf[k] and wait[k] == 0], {}

        def gain(k):  # live values this operation ends, minus those it starts
            operands = set(nodes[k][2])
            ends = sum(1 for o in operands if pending[o] == 1)
            starts = sum(1 for o in operands if leaf[o] and not done[o])
            return ends - starts - (1 if defines[k] and users[k] else 0)
        while ready:
            best = max(ready, key=lambda k: (gain(k), tiebreak(k, stamp, pending, wait)))
            ready.remove(best)
            for o in sorted(set(nodes[best][2])):
                if leaf[o] and not done[o]:
                    done[o] = True
                    order.append(o)
            done[best] = True
            order.append(best)
            for o in set(nodes[best][2]):
                pending[o] -= 1
            for u in users[best]:
                wait[u] -= 1
                if wait[u] == 0:
                    ready.append(u)
                    stamp[u] = len(order)
        return order

    def spill_pressure(order):  # the sum, over the statements, of the live values beyond REGISTERS
        last = {}
        for n, k in enumerate(order):
            for o in nodes[k][2]:
                last[o] = n
        live, total, at = 0, 0, {}
        for n, k in enumerate(order):
            live -= sum(1 for o in set(nodes[k][2]) if last[o] == n)
            if k in last:
                live += 1
            total += max(0, live - REGISTERS)
        return total

    def depth_first(stores):  # each store after its not yet emitted operands, depth first
        done, order = [False] * len(nodes), []
        for root in stores:
            stack = [(root, False)]
            while stack:
                k, expanded = stack.pop()
                if done[k]:
                    continue
                if expanded:
                    done[k] = True
                    order.append(k)
                    continue
                stack.append((k, True))
                stack.extend((o, False) for o in reversed(nodes[k][2]) if not done[o])
        return order

    original = [k for k in range(len(nodes)) if not leaf[k] or users[k]]
    stores = [k for k in range(len(nodes)) if not defines[k]]
    def nearly_done(k, pending):  # operands this operation brings nearest to their last use
        return sum(1.0 / pending[o] for o in set(nodes[k][2]) if not leaf[o])
    def closes(k, wait):  # how near this value brings its nearest user to ready (0: the last operand)
        return -min((wait[u] for u in users[k]), default=0)
    candidates = [original, greedy(lambda k, stamp, pending, wait: -k),
                  greedy(lambda k, stamp, pending, wait: stamp.get(k, 0)),
                  greedy(lambda k, stamp, pending, wait: (nearly_done(k, pending), -k)),
                  greedy(lambda k, stamp, pending, wait: (nearly_done(k, pending), stamp.get(k, 0))),
                  greedy(lambda k, stamp, pending, wait: (closes(k, wait), -k)),
                  greedy(lambda k, stamp, pending, wait: (closes(k, wait), stamp.get(k, 0))),
                  greedy(lambda k, stamp, pending, wait: (closes(k, wait), nearly_done(k, pending), -k))]
    import os
    if os.environ.get("SCHED_DEBUG"):
        print([spill_pressure(c) for c in candidates])
    order = min(candidates, key=spill_pressure)  # the first of equals: CasADi's own order
    assert sorted(order) == original, "unscheduled statements"
    names = {}
    out = []
    free = []  # variable names whose value is dead, reused (CasADi's style: a bounded set of names)
    remaining = [len(u) for u in users]
    for k in order:
        lhs, template, operands = nodes[k]
        rhs = template.format(*(names[o] for o in operands))
        for o in set(operands):
            remaining[o] -= 1
            if remaining[o] == 0:
                heapq.heappush(free, names[o])
        if defines[k]:
            name = heapq.heappop(free) if free else f"a{len(names):03d}"
            names[k] = name
            out.append(f"  {name}={rhs};")
        else:
            out.append(f"  {lhs}={rhs};")
    used = sorted({n for n in names.values()})
    first = statements[0][0]
    decl = [f"  casadi_real {', '.join(used[i:i + 12])};" for i in range(0, len(used), 12)]
    tail = [line for n, line in enumerate(lines) if n > statements[-1][0]]
    head = [line for line in lines[:first] if not line.startswith("  casadi_real ")]
    return "\n".join(head + decl + out + tail)
