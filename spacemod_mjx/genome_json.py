"""Genome files: ``spacemod-genome/1`` (read and written) and ``paper-FED`` (read).

The structural checks that only JSON needs (syntax, keys, types, index ranges)
live here; the design rules are the JAX ones in ``genome.py``, turned into one
line of text that names the node and the rule.
"""

from __future__ import annotations

import heapq
import json
from pathlib import Path

import numpy as np

from spacemod_mjx import genome as G
from spacemod_mjx.config import GenomeConfig
from spacemod_mjx.io import atomic_write_text

FORMAT = "spacemod-genome/1"
PAPER_FORMAT = "paper-FED"
_MODULE_KEYS = {"type", "parent", "face", "name", "note"}


class GenomeError(ValueError):
    """A genome file or genome that is unreadable or breaks a rule. One line."""


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _parse_modules(obj: dict, where: str):
    modules = obj.get("modules")
    if modules is None:
        raise GenomeError(f"{where}: missing key 'modules'")
    if not isinstance(modules, list) or not modules:
        raise GenomeError(f"{where}: 'modules' must be a non-empty list")
    types, parents, faces = [], [], []
    for i, m in enumerate(modules):
        at = f"modules[{i}]"
        if not isinstance(m, dict):
            raise GenomeError(f"{at}: must be an object, got {type(m).__name__}")
        unknown = sorted(set(m) - _MODULE_KEYS)
        if unknown:
            raise GenomeError(f"{at}: unknown key '{unknown[0]}' (allowed: type, parent, face, name, note)")
        if "type" not in m:
            raise GenomeError(f"{at}: missing key 'type'")
        if m["type"] not in G.MODULE_TYPES:
            raise GenomeError(f"{at}.type: unknown module type {m['type']!r} "
                              f"(expected one of {', '.join(G.MODULE_TYPES)})")
        types.append(G.MODULE_TYPES.index(m["type"]))
        if i == 0:
            if "parent" in m or "face" in m:
                raise GenomeError("modules[0]: the root has no 'parent' or 'face'")
            parents.append(-1)
            faces.append(-1)
            continue
        for key in ("parent", "face"):
            if key not in m:
                raise GenomeError(f"{at}: missing key '{key}'")
        p = m["parent"]
        if not _is_int(p):
            raise GenomeError(f"{at}.parent: must be an integer, got {p!r}")
        if not 0 <= p < i:
            raise GenomeError(f"{at}.parent: must be an earlier node (0..{i - 1}), got {p}")
        if m["face"] not in G.FACES:
            raise GenomeError(f"{at}.face: unknown face {m['face']!r} (expected one of {' '.join(G.FACES)})")
        parents.append(p)
        faces.append(G.FACES.index(m["face"]))
    return types, parents, faces


def _parse_paper(obj: dict):
    for key in ("F", "E", "D"):
        if key not in obj:
            raise GenomeError(f"paper-FED: missing key '{key}'")
    F, E, D = obj["F"], obj["E"], obj["D"]
    if not isinstance(F, list) or not F or not all(_is_int(x) for x in F):
        raise GenomeError("paper-FED.F: must be a non-empty list of integers")
    n = len(F)
    for i, x in enumerate(F):
        if not 0 <= x < G.N_TYPES:
            raise GenomeError(f"paper-FED.F[{i}]: unknown node attribute {x} (expected 0..4)")
    if not isinstance(E, list):
        raise GenomeError("paper-FED.E: must be a list of [parent, child] pairs")
    edges, seen = [], set()
    for k, e in enumerate(E):
        if not (isinstance(e, list) and len(e) == 2 and all(_is_int(x) for x in e)):
            raise GenomeError(f"paper-FED.E[{k}]: must be a pair of node indices, got {e!r}")
        a, b = e
        if not (0 <= a < n and 0 <= b < n):
            raise GenomeError(f"paper-FED.E[{k}]: node index out of range 0..{n - 1} in {e}")
        if a == b:
            raise GenomeError(f"paper-FED.E[{k}]: an edge joins node {a} to itself")
        key = frozenset(e)
        if key not in seen:
            seen.add(key)
            edges.append((a, b))
    if len(edges) != n - 1:
        raise GenomeError(f"paper-FED.E: a tree of {n} nodes has {n - 1} edges, got {len(edges)} distinct")
    if not isinstance(D, list) or not all(_is_int(x) for x in D):
        raise GenomeError("paper-FED.D: must be a list of integers")
    if len(D) != len(edges):
        raise GenomeError(f"paper-FED.D: expected {len(edges)} directions (one per edge), got {len(D)}")
    for k, d in enumerate(D):
        if d not in (1, -1, 2, -2, 3, -3):
            raise GenomeError(f"paper-FED.D[{k}]: direction must be one of ±1 ±2 ±3, got {d}")

    # Orient the edges away from the root; the k-th distinct edge carries D[k].
    adj = {i: [] for i in range(n)}
    for k, (a, b) in enumerate(edges):
        adj[a].append((b, k))
        adj[b].append((a, k))
    parent, face = [-1] * n, [-1] * n
    stack, reached = [0], {0}
    while stack:
        u = stack.pop()
        for v, k in adj[u]:
            if v not in reached:
                reached.add(v)
                parent[v], face[v] = u, G.paper_to_face(D[k])
                stack.append(v)
    if len(reached) != n:
        missing = min(set(range(n)) - reached)
        raise GenomeError(f"paper-FED.E: node {missing} is not connected to the root")

    # Renumber into topological order; the identity when the file already is.
    children = {i: [] for i in range(n)}
    for v in range(1, n):
        children[parent[v]].append(v)
    order, heap = [], [0]
    while heap:
        u = heapq.heappop(heap)
        order.append(u)
        for v in children[u]:
            heapq.heappush(heap, v)
    new = {old: i for i, old in enumerate(order)}
    types = [F[old] for old in order]
    parents = [-1 if parent[old] < 0 else new[parent[old]] for old in order]
    faces = [face[old] for old in order]
    return types, parents, faces


def first_violation(g: G.Genome, cfg: GenomeConfig) -> str | None:
    """The message for the lowest node that breaks a rule, or None if valid."""
    v = G.host_violations(g, cfg)
    if not v.any():
        return None
    rule_idx, nodes = np.nonzero(v)
    # Node order first, so the message points at the first bad line of the file;
    # the whole-genome rules 2 and 9 come after every per-node rule.
    whole = {G.RULES.index(r) for r in G.WHOLE_GENOME}
    key = [(r in whole, n, r) for r, n in zip(rule_idx, nodes)]
    _, node, r = min(key)
    return describe(g, G.RULES[r], int(node))


def describe(g: G.Genome, rule: str, i: int) -> str:
    """One line naming the node, the rule and the modules involved."""
    g = G.to_numpy(g)
    t, p, f = g.types, g.parent, g.face
    cells = G.host_cells(g)
    name = lambda k: G.MODULE_TYPES[t[k]] if 0 <= t[k] < G.N_TYPES else f"type {t[k]}"
    live = np.flatnonzero(g.live)
    tag = f" [rule {G.RULE_NUMBER[rule]}]"
    if rule == "structure":
        return f"node {i}: malformed slot (type {t[i]}, parent {p[i]}, face {f[i]}, live {bool(g.live[i])})"
    if rule == "root_control":
        return f"node 0: the root must be a control module, not {name(0)}" + tag
    if rule == "extra_control":
        return f"node {i}: only the root may be a control module" + tag
    if rule == "prop_parent":
        return f"node {i}: propulsion module must be attached to an energy module (parent {p[i]} is {name(p[i])})" + tag
    if rule == "prop_leaf":
        return f"node {i}: cannot attach to propulsion module {p[i]}, which must be a leaf" + tag
    if rule == "energy_one_prop":
        other = next(j for j in live if j < i and p[j] == p[i] and t[j] == G.PROPULSION)
        return (f"node {i}: energy module {p[i]} already carries propulsion module {other}; "
                f"at most one per energy module" + tag)
    if rule == "face_taken":
        other = next(j for j in live if 0 < j < i and p[j] == p[i] and f[j] == f[i])
        return f"node {i}: face {G.FACES[f[i]]} of node {p[i]} already holds node {other}" + tag
    if rule == "face_back":
        return (f"node {i}: face {G.FACES[f[i]]} of node {p[i]} points back at its own parent "
                f"{p[p[i]]}" + tag)
    if rule == "collision":
        other = next(j for j in live if j < i and (cells[j] == cells[i]).all())
        return f"node {i}: cell {tuple(int(x) for x in cells[i])} is already taken by node {other} (volume collision)" + tag
    if rule == "plume":
        front = cells[i] + G.FACE_DIRS[f[i]]
        other = next(j for j in live if (cells[j] == front).all())
        return f"node {i}: the nozzle of propulsion module points at node {other} (its plume must be clear)" + tag
    if rule == "no_auxiliary":
        return "genome: at least one auxiliary module is required" + tag
    if rule == "no_propulsion":
        return "genome: at least one propulsion module is required (--genome.require-propulsion)" + tag
    raise AssertionError(rule)


def from_json(obj, cfg: GenomeConfig = GenomeConfig()) -> G.Genome:
    """Parsed JSON (either format) -> valid host genome, or GenomeError."""
    if not isinstance(obj, dict):
        raise GenomeError(f"genome: top level must be a JSON object, got {type(obj).__name__}")
    fmt = obj.get("format")
    if fmt is None:
        raise GenomeError(f"genome: missing key 'format' (expected '{FORMAT}' or '{PAPER_FORMAT}')")
    if fmt == FORMAT:
        types, parents, faces = _parse_modules(obj, FORMAT)
    elif fmt == PAPER_FORMAT:
        types, parents, faces = _parse_paper(obj)
    else:
        raise GenomeError(f"genome: unknown format {fmt!r} (expected '{FORMAT}' or '{PAPER_FORMAT}')")
    if len(types) > cfg.max_modules:
        raise GenomeError(f"genome: {len(types)} modules exceeds max_modules = {cfg.max_modules} [rule 8]")
    g = G.from_lists(types, parents, faces, cfg.max_modules)
    msg = first_violation(g, cfg)
    if msg is not None:
        raise GenomeError(msg)
    return g


def loads(text: str, cfg: GenomeConfig = GenomeConfig(), source: str = "genome") -> G.Genome:
    if not text.strip():
        raise GenomeError(f"{source}: file is empty")
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise GenomeError(f"{source}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    try:
        return from_json(obj, cfg)
    except GenomeError as e:
        raise GenomeError(f"{source}: {str(e).removeprefix('genome: ')}") from None


def load(path, cfg: GenomeConfig = GenomeConfig()) -> G.Genome:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GenomeError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise GenomeError(f"{path}: is a directory, not a genome file") from None
    except UnicodeDecodeError:
        raise GenomeError(f"{path}: not a text file (invalid UTF-8)") from None
    except OSError as e:
        raise GenomeError(f"{path}: cannot read ({e.strerror})") from None
    return loads(text, cfg, source=str(path))


def to_json(g: G.Genome, name: str | None = None) -> dict:
    """Host genome -> ``spacemod-genome/1`` object."""
    g = G.to_numpy(g)
    modules = []
    for i in np.flatnonzero(g.live):
        m = {"type": G.MODULE_TYPES[g.types[i]]}
        if i > 0:
            m["parent"] = int(g.parent[i])
            m["face"] = G.FACES[g.face[i]]
        modules.append(m)
    out = {"format": FORMAT}
    if name is not None:
        out["name"] = name
    out["modules"] = modules
    return out


def to_paper_fed(g: G.Genome) -> dict:
    """Host genome -> the paper's arrays, each edge written once, parent first."""
    g = G.to_numpy(g)
    live = np.flatnonzero(g.live)
    return {
        "format": PAPER_FORMAT,
        "F": [int(g.types[i]) for i in live],
        "E": [[int(g.parent[i]), int(i)] for i in live[1:]],
        "D": [G.face_to_paper(int(g.face[i])) for i in live[1:]],
    }


def dumps(g: G.Genome, name: str | None = None) -> str:
    """Compact per-module lines, so a genome file stays readable in a diff."""
    obj = to_json(g, name)
    lines = [json.dumps(m) for m in obj.pop("modules")]
    head = json.dumps(obj)[:-1]
    return head + ', "modules": [\n  ' + ",\n  ".join(lines) + "\n]}\n"


def save(path, g: G.Genome, name: str | None = None) -> None:
    """Write atomically: a crash never leaves half a genome file."""
    atomic_write_text(path, dumps(g, name))
