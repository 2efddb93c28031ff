"""The genome file formats, and one rejected example per rule."""

import json

import pytest

from spacemod_mjx import genome as G
from spacemod_mjx import genome_json as J
from spacemod_mjx.config import GenomeConfig

from conftest import GENOMES, ROOT


def mods(*rows):
    """rows: (type,) for the root, then (type, parent, face)."""
    out = [{"type": rows[0][0]}]
    out += [{"type": t, "parent": p, "face": f} for t, p, f in rows[1:]]
    return {"format": J.FORMAT, "modules": out}


def test_paper_fig1_loads_as_eleven_modules(fig1_path):
    g = J.load(fig1_path)
    types = [G.MODULE_TYPES[t] for t in g.types[g.live]]
    assert types == ["control", "connector", "energy", "connector", "auxiliary", "energy",
                     "propulsion", "propulsion", "auxiliary", "energy", "propulsion"]
    assert g.num_modules() == 11


def test_shared_example_matches_asset(fig1_path):
    shared = ROOT.parent / "shared" / "examples" / "paper_fig1.json"
    if shared.exists():
        assert G.equal(J.load(shared), J.load(fig1_path))


def test_paper_fed_equals_spacemod_form(fig1_path):
    g = J.load(fig1_path)
    assert G.equal(J.load(GENOMES / "paper_fig1_fed.json"), g)
    # ... and the writer's own paper form (edges once) reads back the same.
    assert G.equal(J.from_json(J.to_paper_fed(g)), g)


def test_paper_fed_renumbers_into_topological_order():
    # Node 1 hangs on node 2: the loader renumbers so parents come first.
    fed = {"format": "paper-FED", "F": [0, 2, 1, 3], "E": [[0, 2], [2, 1], [1, 3]], "D": [1, 2, 3]}
    g = J.from_json(fed)
    assert list(g.types[g.live]) == [G.CONTROL, G.AUXILIARY, G.ENERGY, G.PROPULSION]
    assert list(g.parent[g.live]) == [-1, 0, 1, 2]


def test_json_round_trip_all_assets():
    for path in sorted(GENOMES.glob("*.json")):
        g = J.load(path)
        assert G.equal(J.loads(J.dumps(g)), g), path
        assert J.to_json(J.loads(J.dumps(g, name="x"))) == J.to_json(g)


def test_save_is_atomic_and_loadable(tmp_path, fig1_path):
    g = J.load(fig1_path)
    out = tmp_path / "g.json"
    J.save(out, g, name="copy")
    assert G.equal(J.load(out), g)
    assert [p.name for p in tmp_path.iterdir()] == ["g.json"]


RULE_CASES = [
    # rule 1
    (mods(("auxiliary",), ("control", 0, "+x")),
     "node 0: the root must be a control module, not auxiliary [rule 1]"),
    (mods(("control",), ("auxiliary", 0, "+x"), ("control", 1, "+x")),
     "node 2: only the root may be a control module [rule 1]"),
    # rule 2
    (mods(("control",), ("energy", 0, "+x")),
     "genome: at least one auxiliary module is required [rule 2]"),
    # rule 3, both halves
    (mods(("control",), ("auxiliary", 0, "-y"), ("connector", 0, "+x"), ("propulsion", 2, "+x")),
     "node 3: propulsion module must be attached to an energy module (parent 2 is connector) [rule 3]"),
    (mods(("control",), ("auxiliary", 0, "-y"), ("energy", 0, "+x"), ("propulsion", 2, "+y"),
          ("auxiliary", 3, "+x")),
     "node 4: cannot attach to propulsion module 3, which must be a leaf [rule 3]"),
    # rule 4
    (mods(("control",), ("auxiliary", 0, "-y"), ("energy", 0, "+x"), ("propulsion", 2, "+x"),
          ("propulsion", 2, "+y")),
     "node 4: energy module 2 already carries propulsion module 3; at most one per energy module [rule 4]"),
    # rule 5
    (mods(("control",), ("auxiliary", 0, "+x"), ("connector", 0, "+y"), ("connector", 2, "+x"),
          ("connector", 1, "+y")),
     "node 4: cell (1, 1, 0) is already taken by node 3 (volume collision) [rule 5]"),
    # rule 6, both halves
    (mods(("control",), ("auxiliary", 0, "+x"), ("connector", 0, "+x")),
     "node 2: face +x of node 0 already holds node 1 [rule 6]"),
    (mods(("control",), ("auxiliary", 0, "+x"), ("connector", 1, "-x")),
     "node 2: face -x of node 1 points back at its own parent 0 [rule 6]"),
    # rule 7
    (mods(("control",), ("energy", 0, "+x"), ("propulsion", 1, "+y"), ("auxiliary", 0, "+y"),
          ("connector", 3, "+y"), ("connector", 4, "+x")),
     "node 2: the nozzle of propulsion module points at node 5 (its plume must be clear) [rule 7]"),
]


@pytest.mark.parametrize("obj,message", RULE_CASES, ids=[m.split("[")[-1][:-1] + f"-{i}" for i, (_, m) in enumerate(RULE_CASES)])
def test_each_rule_rejects_with_its_message(obj, message):
    with pytest.raises(J.GenomeError) as e:
        J.from_json(obj)
    assert str(e.value) == message


def test_rule_8_max_modules():
    chain = [("control",), ("auxiliary", 0, "+x")] + [("connector", i, "+x") for i in range(1, 16)]
    with pytest.raises(J.GenomeError, match=r"17 modules exceeds max_modules = 16 \[rule 8\]"):
        J.from_json(mods(*chain))
    # The bound is configurable.
    g = J.from_json(mods(*chain), GenomeConfig(max_modules=20))
    assert g.num_modules() == 17


def test_plume_rule_can_be_switched_off():
    obj = RULE_CASES[-1][0]
    g = J.from_json(obj, GenomeConfig(plume_rule=False))
    assert g.num_modules() == 6


def test_rule_9_requires_a_thruster_only_when_asked():
    two = mods(("control",), ("auxiliary", 0, "+x"))
    assert J.from_json(two).num_modules() == 2
    with pytest.raises(J.GenomeError) as e:
        J.from_json(two, GenomeConfig(require_propulsion=True))
    assert str(e.value) == "genome: at least one propulsion module is required (--genome.require-propulsion) [rule 9]"
    # A per-node rule is reported first, as for rule 2.
    with pytest.raises(J.GenomeError, match=r"^node 2: "):
        J.from_json(mods(("control",), ("auxiliary", 0, "+x"), ("auxiliary", 0, "+x")),
                    GenomeConfig(require_propulsion=True))


def test_single_control_can_be_switched_off():
    obj = RULE_CASES[1][0]
    assert J.from_json(obj, GenomeConfig(single_control=False)).num_modules() == 3


@pytest.mark.parametrize("text,message", [
    ("", "file is empty"),
    ("   \n", "file is empty"),
    ('{"format": "spacemod-genome/1", "modules": [', "not valid JSON"),
    ("[1, 2]", "top level must be a JSON object, got list"),
    ('{"modules": []}', "missing key 'format'"),
    ('{"format": "genome/9", "modules": []}', "unknown format 'genome/9'"),
    ('{"format": "spacemod-genome/1"}', "missing key 'modules'"),
    ('{"format": "spacemod-genome/1", "modules": []}', "'modules' must be a non-empty list"),
    ('{"format": "spacemod-genome/1", "modules": [3]}', "modules[0]: must be an object, got int"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "brain"}]}', "modules[0].type: unknown module type 'brain'"),
    ('{"format": "spacemod-genome/1", "modules": [{}]}', "modules[0]: missing key 'type'"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control", "face": "+x"}]}', "the root has no 'parent' or 'face'"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control"}, {"type": "auxiliary", "face": "+x"}]}', "modules[1]: missing key 'parent'"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control"}, {"type": "auxiliary", "parent": 1, "face": "+x"}]}', "modules[1].parent: must be an earlier node (0..0), got 1"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control"}, {"type": "auxiliary", "parent": "0", "face": "+x"}]}', "modules[1].parent: must be an integer"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control"}, {"type": "auxiliary", "parent": true, "face": "+x"}]}', "modules[1].parent: must be an integer"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control"}, {"type": "auxiliary", "parent": 0, "face": "x+"}]}', "modules[1].face: unknown face 'x+'"),
    ('{"format": "spacemod-genome/1", "modules": [{"type": "control", "colour": "red"}]}', "modules[0]: unknown key 'colour'"),
    ('{"format": "paper-FED", "F": [0, 1], "E": [[0, 1]]}', "paper-FED: missing key 'D'"),
    ('{"format": "paper-FED", "F": [0, 1], "E": [[0, 5]], "D": [1]}', "paper-FED.E[0]: node index out of range"),
    ('{"format": "paper-FED", "F": [0, 1], "E": [[0, 1]], "D": [4]}', "paper-FED.D[0]: direction must be one of"),
    ('{"format": "paper-FED", "F": [0, 1, 1], "E": [[0, 1]], "D": [1]}', "a tree of 3 nodes has 2 edges, got 1"),
    ('{"format": "paper-FED", "F": [0, 1, 1, 1], "E": [[0, 1], [1, 0], [2, 3], [3, 2], [1, 2], [2, 1], [0, 1]], "D": [1, 1]}', "expected 3 directions"),
    ('{"format": "paper-FED", "F": [0, 9], "E": [[0, 1]], "D": [1]}', "paper-FED.F[1]: unknown node attribute 9"),
])
def test_structural_errors_are_one_line(text, message):
    with pytest.raises(J.GenomeError) as e:
        J.loads(text, source="g.json")
    msg = str(e.value)
    assert message in msg and msg.startswith("g.json: ") and "\n" not in msg


def test_unreadable_files(tmp_path):
    with pytest.raises(J.GenomeError, match="no such file"):
        J.load(tmp_path / "missing.json")
    with pytest.raises(J.GenomeError, match="is a directory"):
        J.load(tmp_path)
    bad = tmp_path / "bin.json"
    bad.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(J.GenomeError, match="invalid UTF-8"):
        J.load(bad)


def test_extra_top_level_keys_are_ignored(fig1_path):
    obj = json.loads(fig1_path.read_text())
    obj["anything"] = {"nested": [1, 2]}
    assert G.equal(J.from_json(obj), J.load(fig1_path))


def test_array_structure_rule_catches_malformed_slots(fig1_path):
    g = J.load(fig1_path)
    holes = g.replace(live=g.live.copy())
    holes.live[3] = False  # live slots must be a prefix
    v = G.host_violations(holes)
    assert v[G.RULES.index("structure")].any() and not v[1:].any()
    assert not G.host_violations(g).any()


def test_examples_in_the_format_document_are_true():
    import re
    text = (ROOT / "docs" / "genome-format.md").read_text()
    blocks = [json.loads(b) for b in re.findall(r"```json\n(.*?)```", text, re.S)]
    assert [b["format"] for b in blocks] == [J.FORMAT, J.PAPER_FORMAT]
    a, b = (J.from_json(x) for x in blocks)
    assert G.equal(a, b)
    assert G.host_cells(a)[1:4].tolist() == [[-1, 0, 0], [0, 0, 1], [0, 0, 2]]
