"""The step Function as a graph the fixed-point emitter can reason about.

CasADi's SX algorithm is a list of instructions on reused work slots, with
every if_else evaluated on both sides.  For integer code on a small core
that wastes the expensive operations, so this module rewrites it:

- SSA: one node per instruction, arguments by node; common subexpressions
  (the scheduler's error terms appear once in the command and again in the
  state update) are merged, and nodes no output needs are dropped;
- guards: every node gets the condition under which its value is needed, as
  a disjunction of conjunctions of (node, polarity) literals; the emitter
  computes a node only under its guard, so a runtime option's other branches
  and a discarded division cost nothing;
- intervals: the real range of every node, from the ranges of the inputs, by
  interval arithmetic; the emitter picks formats from them so that no sum,
  product or shift in between can overflow.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca

from ..errors import JetgenError
from .emit import op_name

Literal = tuple[int, bool]  # (condition node, wanted truth)
Term = frozenset[Literal]  # a conjunction
Guard = frozenset[Term]  # a disjunction; {frozenset()} is "always"
ALWAYS: Guard = frozenset({frozenset()})
MAX_TERMS = 4  # a guard with more terms is simply "always"

# Private ops of this graph (CasADi's are >= 0): one CORDIC vectoring of (y, x) serves
# hypot(x, y) and atan2(y, x); its two results are read by MAGNITUDE and ANGLE nodes.
POLAR, MAGNITUDE, ANGLE = -1, -2, -3
# if_else(c, a, b) arrives as if_else_zero(c, a) + if_else_zero(!c, b); as one SELECT(c, a, b)
# its range is that of a or b, not of their sum, and neither side needs the other's format.
SELECT = -4
PRIVATE_NAMES = {POLAR: "polar", MAGNITUDE: "magnitude", ANGLE: "angle", SELECT: "select"}

COMMUTATIVE = {ca.OP_ADD, ca.OP_MUL, ca.OP_EQ, ca.OP_NE, ca.OP_AND, ca.OP_OR, ca.OP_FMIN,
               ca.OP_FMAX}  # fmt: skip
SELF_COMPARISON = {ca.OP_LT: 0.0, ca.OP_NE: 0.0, ca.OP_LE: 1.0, ca.OP_EQ: 1.0, ca.OP_FMIN: None,
                   ca.OP_FMAX: None}  # fmt: skip
BOOLEAN = {ca.OP_LT, ca.OP_LE, ca.OP_EQ, ca.OP_NE, ca.OP_NOT, ca.OP_AND, ca.OP_OR}


@dataclass
class Node:
    op: int
    args: tuple[int, ...] = ()
    value: float = 0.0  # OP_CONST
    where: tuple[int, int] = (0, 0)  # OP_INPUT: (input, element)
    k: int = 0  # the instruction it came from (for observed ranges)
    lo: float = 0.0  # interval
    hi: float = 0.0
    guard: Guard = ALWAYS
    users: list[int] = field(default_factory=list)

    @property
    def magnitude(self) -> float:
        return max(abs(self.lo), abs(self.hi))


@dataclass
class Graph:
    nodes: list[Node]
    outputs: list[tuple[tuple[int, int], int]]  # ((output, element), node)

    def order(self) -> list[int]:
        """Live nodes in an order where arguments and guard conditions come first,
        keeping nodes of one guard together."""
        done, stuck = self._schedule()
        if stuck:
            raise JetgenError("fixed point: the guarded graph has a cycle")  # see assign_guards
        return done

    def unordered(self) -> set[int]:
        return self._schedule()[1]

    def _schedule(self) -> tuple[list[int], set[int]]:
        live = sorted(self.live())
        deps: dict[int, set[int]] = {}
        for i in live:
            n = self.nodes[i]
            deps[i] = set(n.args) | {lit[0] for term in n.guard for lit in term}
        users: dict[int, list[int]] = {i: [] for i in live}
        for i in live:
            for d in deps[i]:
                users[d].append(i)
        waiting = {i: len(deps[i]) for i in live}
        ready = [i for i in live if waiting[i] == 0]
        done: list[int] = []
        current: Guard | None = None
        while ready:
            same = [i for i in ready if self.nodes[i].guard == current]
            i = min(same) if same else min(ready)
            ready.remove(i)
            done.append(i)
            current = self.nodes[i].guard
            for u in users[i]:
                waiting[u] -= 1
                if waiting[u] == 0:
                    ready.append(u)
        return done, set(live) - set(done)

    @property
    def outputs_of(self) -> set[int]:
        """The nodes that are outputs."""
        return {i for _, i in self.outputs}

    def live(self) -> set[int]:
        seen: set[int] = set()
        stack = [i for _, i in self.outputs]
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            stack.extend(self.nodes[i].args)
        return seen


def from_function(fun: ca.Function) -> Graph:
    """SSA nodes of ``fun``'s algorithm with common subexpressions merged."""
    nodes: list[Node] = []
    slot: dict[int, int] = {}
    known: dict[tuple, int] = {}
    outputs: list[tuple[tuple[int, int], int]] = []

    def intern(node: Node, key: tuple) -> int:
        if key not in known:
            known[key] = len(nodes)
            nodes.append(node)
        return known[key]

    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        out, arg = fun.instruction_output(k), fun.instruction_input(k)
        if op == ca.OP_OUTPUT:
            outputs.append(((out[0], out[1]), slot[arg[0]]))
            continue
        if op == ca.OP_INPUT:
            node = Node(op, where=(arg[0], arg[1]), k=k)
            key: tuple = (op, arg[0], arg[1])
        elif op == ca.OP_CONST:
            node = Node(op, value=float(fun.instruction_constant(k)), k=k)
            key = (op, node.value)
        else:
            args = tuple(slot[a] for a in arg if a >= 0)
            if op == ca.OP_ASSIGN:
                slot[out[0]] = args[0]
                continue
            if op == ca.OP_DIV and nodes[args[1]].op == ca.OP_CONST and nodes[args[1]].value:
                # a / c is a * (1 / c): a product instead of a division loop
                inverse = 1.0 / nodes[args[1]].value
                if (ca.OP_CONST, inverse) not in known:
                    known[(ca.OP_CONST, inverse)] = len(nodes)
                    nodes.append(Node(ca.OP_CONST, value=inverse, k=-1))
                op, args = ca.OP_MUL, (args[0], known[(ca.OP_CONST, inverse)])
            value = 0.0
            if len(args) == 2 and args[0] == args[1] and op in SELF_COMPARISON:
                # a value compared with itself (integers: no NaN) is a constant, and a C
                # compiler refuses the comparison as tautological
                if SELF_COMPARISON[op] is None:  # fmin(x, x), fmax(x, x): x
                    slot[out[0]] = args[0]
                    continue
                op, args, value = ca.OP_CONST, (), SELF_COMPARISON[op]
            if op in (ca.OP_HYPOT, ca.OP_ATAN2):  # a projection of one polar node
                pair = args if op == ca.OP_ATAN2 else (args[1], args[0])
                if op == ca.OP_HYPOT and (POLAR, pair) not in known:
                    pair = args if (POLAR, args) in known else pair  # either order will do
                if (POLAR, pair) not in known:
                    known[(POLAR, pair)] = len(nodes)
                    nodes.append(Node(POLAR, pair, k=-1))
                op, args = (MAGNITUDE if op == ca.OP_HYPOT else ANGLE), (known[(POLAR, pair)],)
            if op == ca.OP_ADD and all(nodes[a].op == ca.OP_IF_ELSE_ZERO for a in args):
                (c0, t0), (c1, t1) = (_root(nodes, nodes[a].args[0]) for a in args)
                if c0 == c1 and t0 != t1:  # complementary conditions: a choice, not a sum
                    yes, no = (args[0], args[1]) if t0 else (args[1], args[0])
                    op, args = SELECT, (c0, nodes[yes].args[1], nodes[no].args[1])
            if op == ca.OP_MUL:
                choice = _choice_of_constants(nodes, args)
                if choice is not None:
                    # x * if_else(c, k1, k2) is if_else(c, x k1, x k2): two constant products
                    # (a MULS or a shift each), one under each branch, instead of a product
                    # of two variables; a sign times a parameter is the common case.
                    select, x = choice
                    c, k1, k2 = nodes[select].args
                    pairs = [tuple(sorted((x, kj))) for kj in (k1, k2)]
                    sides = [intern(Node(ca.OP_MUL, p, k=k), (ca.OP_MUL, p)) for p in pairs]
                    op, args = SELECT, (c, *sides)
            if op in COMMUTATIVE:
                args = tuple(sorted(args))
            node = Node(op, args, value=value, k=k)
            key = (op, value) if op == ca.OP_CONST else (op, args)
        slot[out[0]] = intern(node, key)
    graph = Graph(nodes, outputs)
    for i in graph.live():
        for a in set(nodes[i].args):
            nodes[a].users.append(i)
    return graph


def share_reciprocals(graph: Graph, divisions: dict[int, list[int]],
                      recorded: dict[int, int]) -> tuple[Graph, set[int]]:  # fmt: skip
    """The graph with a / d, for each divisor d and the divisions of it listed in
    ``divisions``, rewritten as a * (1 / d): one reciprocal, placed right after d, and a
    product for each.  Nodes are renumbered so that arguments still come first; the
    reciprocal of d takes the instruction index ``recorded[d]`` (its observed range).
    Returns the new graph and its reciprocal nodes."""
    nodes: list[Node] = []
    new: dict[int, int] = {}
    inverse: dict[int, int] = {}
    rewritten = {u: d for d, users in divisions.items() for u in users}
    for i, old in enumerate(graph.nodes):
        args = tuple(new[a] for a in old.args)
        op = old.op
        if i in rewritten:
            op, args = ca.OP_MUL, tuple(sorted((args[0], inverse[rewritten[i]])))
        new[i] = len(nodes)
        nodes.append(Node(op, args, value=old.value, where=old.where, k=old.k))
        if i in divisions:
            inverse[i] = len(nodes)
            nodes.append(Node(ca.OP_INV, (new[i],), k=recorded[i]))
    shared = Graph(nodes, [(where, new[i]) for where, i in graph.outputs])
    for i in shared.live():
        for a in set(nodes[i].args):
            nodes[a].users.append(i)
    return shared, set(inverse.values())


def _choice_of_constants(nodes: list[Node], args: tuple[int, ...]) -> tuple[int, int] | None:
    """(the SELECT, the other factor) where a product's one factor chooses between two
    constants of one magnitude (a sign) and the other is not a constant.  Of one magnitude
    only: each side x k then takes the product's recorded range, |x k| = |x| |k| at every
    sample whichever side was chosen, which also holds where a side is computed unchosen or
    merged with another x k of the step.  Sides of different magnitudes would need ranges of
    their own (x 100 recorded only where |x| was small would saturate where it is not)."""
    for s, x in (args, args[::-1]):
        n = nodes[s]
        if n.op == SELECT and nodes[x].op != ca.OP_CONST and all(
                nodes[j].op == ca.OP_CONST for j in n.args[1:]) and abs(
                nodes[n.args[1]].value) == abs(nodes[n.args[2]].value):  # fmt: skip
            return s, x
    return None


def _root(nodes: list[Node], cond: int) -> Literal:
    """A condition as (innermost non-NOT node, truth)."""
    truth = True
    while nodes[cond].op == ca.OP_NOT:
        cond, truth = nodes[cond].args[0], not truth
    return cond, truth


# -- guards ---------------------------------------------------------------------------------
def _literal(graph: Graph, cond: int, truth: bool = True) -> Literal:
    """A condition as a literal on its innermost non-NOT node."""
    node, polarity = _root(graph.nodes, cond)
    return node, polarity == truth


def _simplify(terms: set[Term]) -> Guard:
    changed = True
    while changed:
        changed = False
        for t in list(terms):  # absorption: t | (t & x) == t
            if any(o < t for o in terms):
                terms.discard(t)
                changed = True
        for t in list(terms):  # merge: (t & a) | (t & !a) == t
            for lit in t:
                twin = (t - {lit}) | {(lit[0], not lit[1])}
                if twin in terms and t in terms:
                    terms -= {t, twin}
                    terms.add(t - {lit})
                    changed = True
    if len(terms) > MAX_TERMS or frozenset() in terms:
        return ALWAYS
    return frozenset(terms)


def assign_guards(graph: Graph) -> None:
    """The condition under which each live node is needed (consumers first).

    A condition that itself depends on the node it would guard cannot be
    evaluated before it: such a node is computed always.  So is every node of a
    cycle that guards and arguments together would form.
    """
    forced: set[int] = set()
    while True:
        _guards(graph, forced)
        stuck = graph.unordered()
        if not stuck:
            return
        forced |= stuck


def _guards(graph: Graph, forced: set[int]) -> None:
    live = graph.live()
    needed_by_output = {i for _, i in graph.outputs}
    ancestors: dict[int, set[int]] = {}

    def ancestors_of(i: int) -> set[int]:
        if i not in ancestors:
            found: set[int] = set()
            stack = list(graph.nodes[i].args)
            while stack:
                j = stack.pop()
                if j not in found:
                    found.add(j)
                    stack.extend(graph.nodes[j].args)
            ancestors[i] = found
        return ancestors[i]

    for i in sorted(live, reverse=True):  # users have larger indices than their arguments
        node = graph.nodes[i]
        if i in needed_by_output or i in forced:
            node.guard = ALWAYS
            continue
        terms: set[Term] = set()
        for u in node.users:
            user = graph.nodes[u]
            for term in user.guard:
                if user.op == ca.OP_IF_ELSE_ZERO and user.args[1] == i and user.args[0] != i:
                    terms.add(term | {_literal(graph, user.args[0])})
                elif user.op == SELECT and user.args[0] != i and user.args[1] != user.args[2]:
                    truth = user.args[1] == i  # i is the value of one side only
                    terms.add(term | {_literal(graph, user.args[0], truth)})
                else:
                    terms.add(term)
        guard = _simplify(terms)
        if any(i in ancestors_of(lit[0]) or lit[0] == i for t in guard for lit in t):
            guard = ALWAYS
        node.guard = guard


# -- integer values -------------------------------------------------------------------------
INTEGER_CLOSED = {ca.OP_ADD, ca.OP_SUB, ca.OP_MUL, ca.OP_NEG, ca.OP_TWICE, ca.OP_SQ, ca.OP_FABS,
                  ca.OP_FMIN, ca.OP_FMAX, ca.OP_SIGN}  # fmt: skip


def computed_from(graph: Graph, seed) -> set[int]:
    """The live nodes computed from the nodes ``seed`` takes (a predicate of a node) and
    constants alone: those nodes, constants, and every other node whose arguments all are."""
    found: set[int] = set()
    for i in sorted(graph.live()):
        n = graph.nodes[i]
        if n.op == ca.OP_CONST or seed(n) or (
                n.op != ca.OP_INPUT and n.args and all(a in found for a in n.args)):  # fmt: skip
            found.add(i)
    return found


def integer_valued(graph: Graph, inputs: set[tuple[int, int]]) -> set[int]:
    """The live nodes whose value is always an integer: the given inputs, integer constants,
    conditions and floors, and sums, products and choices of integers."""
    found: set[int] = set()
    for i in sorted(graph.live()):
        n = graph.nodes[i]
        if n.op == ca.OP_INPUT:
            whole = n.where in inputs
        elif n.op == ca.OP_CONST:
            whole = float(n.value).is_integer()
        elif n.op in BOOLEAN or n.op == ca.OP_FLOOR:
            whole = True
        elif n.op in INTEGER_CLOSED:
            whole = all(a in found for a in n.args)
        elif n.op == SELECT:
            whole = n.args[1] in found and n.args[2] in found
        elif n.op == ca.OP_IF_ELSE_ZERO:
            whole = n.args[1] in found
        else:
            whole = False
        if whole:
            found.add(i)
    return found


# -- intervals ------------------------------------------------------------------------------
def _product(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    corners = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return min(corners), max(corners)


def _square(a: tuple[float, float]) -> tuple[float, float]:
    lo, hi = a
    return (0.0 if lo <= 0 <= hi else min(lo * lo, hi * hi)), max(lo * lo, hi * hi)


def assign_intervals(graph: Graph, input_range: Callable[[Node], tuple[float, float]],
                     unbounded: Callable[[Node], tuple[float, float]],
                     settle: Callable[[int, Node], None]) -> None:  # fmt: skip
    """Interval arithmetic over the live nodes, in order.

    ``input_range`` gives an input's interval; ``unbounded`` the interval of a
    node whose result interval arithmetic cannot bound (a quotient whose divisor
    may vanish): the emitter saturates such a node to it.  ``settle`` is called
    on each node once its interval is known, before its users: it picks the
    format and widens the interval by the node's rounding error, so that the
    intervals hold the computed integers and not only the exact values.
    """
    for i in sorted(graph.live()):
        n = graph.nodes[i]
        a = [(graph.nodes[j].lo, graph.nodes[j].hi) for j in n.args]
        op = n.op
        if op == ca.OP_INPUT:
            r = input_range(n)
        elif op == ca.OP_CONST:
            r = (n.value, n.value)
        elif op == ca.OP_ADD:
            r = (a[0][0] + a[1][0], a[0][1] + a[1][1])
        elif op == ca.OP_SUB:
            r = (a[0][0] - a[1][1], a[0][1] - a[1][0])
        elif op == ca.OP_NEG:
            r = (-a[0][1], -a[0][0])
        elif op == ca.OP_TWICE:
            r = (2 * a[0][0], 2 * a[0][1])
        elif op == ca.OP_MUL:
            r = _square(a[0]) if n.args[0] == n.args[1] else _product(a[0], a[1])
        elif op == ca.OP_SQ:
            r = _square(a[0])
        elif op in (ca.OP_DIV, ca.OP_INV):
            num = a[0] if op == ca.OP_DIV else (1.0, 1.0)
            den = a[1] if op == ca.OP_DIV else a[0]
            if den[0] > 0 or den[1] < 0:
                r = _product(num, (1 / den[1], 1 / den[0]))
                sat = unbounded(n)
                r = (max(r[0], sat[0]), min(r[1], sat[1]))
            else:
                r = unbounded(n)
        elif op == ca.OP_SQRT:
            r = (math.sqrt(max(a[0][0], 0.0)), math.sqrt(max(a[0][1], 0.0)))
        elif op in (ca.OP_SIN, ca.OP_COS, ca.OP_SIGN):
            r = (-1.0, 1.0)
        elif op in (ca.OP_ATAN2, ANGLE, POLAR):  # a polar node's own value is its angle
            r = (-math.pi, math.pi)
        elif op == MAGNITUDE:
            y, x = (graph.nodes[j] for j in graph.nodes[n.args[0]].args)
            r = (0.0, math.hypot(y.magnitude, x.magnitude))
        elif op == ca.OP_FLOOR:
            r = (math.floor(a[0][0]), math.floor(a[0][1]))
        elif op == ca.OP_FABS:
            lo, hi = a[0]
            r = (0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi)), max(abs(lo), abs(hi)))
        elif op in (ca.OP_FMIN, ca.OP_FMAX):
            pick = min if op == ca.OP_FMIN else max
            r = (pick(a[0][0], a[1][0]), pick(a[0][1], a[1][1]))
        elif op in BOOLEAN:
            r = (0.0, 1.0)
        elif op == ca.OP_REMAINDER:  # by a constant c: within [-c/2, c/2], or itself if inside
            half = abs(graph.nodes[n.args[1]].value) / 2
            r = a[0] if -half <= a[0][0] and a[0][1] <= half else (-half, half)
        elif op == ca.OP_IF_ELSE_ZERO:
            r = (min(0.0, a[1][0]), max(0.0, a[1][1]))
        elif op == SELECT:
            r = (min(a[1][0], a[2][0]), max(a[1][1], a[2][1]))
        else:
            raise JetgenError(f"fixed point: {op_name(op)} has no fixed-point spelling yet")
        n.lo, n.hi = float(r[0]), float(r[1])
        settle(i, n)

