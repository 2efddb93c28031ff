"""Fuzzing the genome loader: mutated valid files are either accepted, and then
valid by the independent statement of the rules, or rejected with one line."""

import copy
import json

from hypothesis import given, settings, strategies as st

from spacemod_mjx import genome as G
from spacemod_mjx import genome_json as J
from spacemod_mjx.config import GenomeConfig
from reference_rules import reference_valid
from conftest import GENOMES

SEEDS = [json.loads((GENOMES / n).read_text()) for n in ("paper_fig1.json", "six_thrusters.json",
                                                          "symmetric_cross.json")]
ALLOWED = {"type", "parent", "face", "name", "note"}
MAX = GenomeConfig().max_modules

odd = st.sampled_from([None, "", "0", 1.5, True, [], {}, -1, 99])
type_value = st.one_of(st.sampled_from(G.MODULE_TYPES), st.sampled_from(["brain", "Control", 3]), odd)
parent_value = st.one_of(st.integers(-2, 18), odd)
face_value = st.one_of(st.sampled_from(G.FACES), st.sampled_from(["x+", "+X", "x", 0]), odd)


@st.composite
def mutated(draw):
    """(text, obj or None): a valid genome file after 1-4 random edits; obj is
    None when the text was truncated."""
    obj = copy.deepcopy(draw(st.sampled_from(SEEDS)))
    mods = obj["modules"]
    for _ in range(draw(st.integers(1, 4))):
        if not mods:
            break
        i = draw(st.integers(0, len(mods) - 1))
        kind = draw(st.sampled_from(["type", "parent", "face", "delete", "drop_key", "extra_key",
                                     "duplicate", "not_object"]))
        if kind in ("type", "parent", "face") and isinstance(mods[i], dict):
            mods[i][kind] = draw({"type": type_value, "parent": parent_value, "face": face_value}[kind])
        elif kind == "delete":
            mods.pop(i)
        elif kind == "drop_key" and isinstance(mods[i], dict) and mods[i]:
            mods[i].pop(draw(st.sampled_from(sorted(mods[i]))))
        elif kind == "extra_key" and isinstance(mods[i], dict):
            mods[i][draw(st.sampled_from(["colour", "name", "mass"]))] = "x"
        elif kind == "duplicate":
            mods.append(copy.deepcopy(mods[i]))
        elif kind == "not_object":
            mods[i] = draw(odd)
    text = json.dumps(obj)
    if draw(st.booleans()) and draw(st.integers(0, 9)) == 0:
        return text[:draw(st.integers(0, len(text) - 1))], None
    return text, obj


def independent_verdict(obj) -> bool:
    """Whether ``obj`` is a valid spacemod-genome/1 body, decided without the loader."""
    mods = obj.get("modules")
    if not isinstance(mods, list) or not mods or len(mods) > MAX:
        return False
    types, parents, faces = [], [], []
    for i, m in enumerate(mods):
        if not isinstance(m, dict) or not set(m) <= ALLOWED or m.get("type") not in G.MODULE_TYPES:
            return False
        types.append(G.MODULE_TYPES.index(m["type"]))
        if i == 0:
            if "parent" in m or "face" in m:
                return False
            parents.append(-1)
            faces.append(-1)
            continue
        p, f = m.get("parent"), m.get("face")
        if type(p) is not int or not 0 <= p < i or f not in G.FACES:
            return False
        parents.append(p)
        faces.append(G.FACES.index(f))
    return reference_valid(G.from_lists(types, parents, faces, MAX))


@settings(max_examples=400, deadline=None)
@given(mutated())
def test_loader_accepts_exactly_the_valid_mutants(case):
    text, obj = case
    try:
        g = J.loads(text, source="f.json")
    except J.GenomeError as e:
        msg = str(e)
        assert msg.startswith("f.json: ") and "\n" not in msg and len(msg) < 300, msg
        assert obj is None or not independent_verdict(obj), f"rejected a valid genome: {msg}"
        return
    assert obj is not None and independent_verdict(obj), "accepted an invalid genome"
    assert reference_valid(g)
    assert J.to_json(g)["modules"] == [{k: v for k, v in m.items() if k in ("type", "parent", "face")}
                                       for m in obj["modules"]]
