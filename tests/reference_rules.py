"""An independent, plain-Python statement of the design rules, used only to
cross-check the JAX rules in ``spacemod_mjx.genome``."""

import numpy as np

from spacemod_mjx import genome as G

DIRS = [tuple(int(x) for x in d) for d in G.FACE_DIRS]


def reference_valid(g, plume_rule=True, single_control=True, require_propulsion=False) -> bool:
    t, p, f, live = (np.asarray(x) for x in (g.types, g.parent, g.face, g.live))
    n = int(live.sum())
    if not live[:n].all() or live[n:].any() or n == 0:
        return False
    if (t[n:] != -1).any() or (p[n:] != -1).any() or (f[n:] != -1).any():
        return False
    if p[0] != -1 or f[0] != -1:
        return False
    cell = {0: (0, 0, 0)}
    children = {i: {} for i in range(n)}
    for i in range(1, n):
        if not (0 <= p[i] < i and 0 <= f[i] < 6 and 0 <= t[i] < 5):
            return False
        if f[i] in children[p[i]]:
            return False                       # rule 6: one child per face
        children[p[i]][f[i]] = i
        if p[i] > 0 and f[i] == (f[p[i]] ^ 1):
            return False                       # rule 6: back face
        cell[i] = tuple(a + b for a, b in zip(cell[p[i]], DIRS[f[i]]))
    if not 0 <= t[0] < 5 or t[0] != G.CONTROL:
        return False                           # rule 1
    if single_control and any(t[i] == G.CONTROL for i in range(1, n)):
        return False
    if not any(t[i] == G.AUXILIARY for i in range(n)):
        return False                           # rule 2
    if require_propulsion and not any(t[i] == G.PROPULSION for i in range(n)):
        return False                           # rule 9
    if len(set(cell.values())) != n:
        return False                           # rule 5
    occupied = set(cell.values())
    for i in range(1, n):
        if t[p[i]] == G.PROPULSION:
            return False                       # rule 3: leaf
        if t[i] == G.PROPULSION:
            if t[p[i]] != G.ENERGY:
                return False                   # rule 3: on energy
            if sum(1 for j in children[p[i]].values() if t[j] == G.PROPULSION) > 1:
                return False                   # rule 4
            front = tuple(a + b for a, b in zip(cell[i], DIRS[f[i]]))
            if plume_rule and front in occupied:
                return False                   # rule 7
    return True
