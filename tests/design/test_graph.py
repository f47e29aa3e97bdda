"""Design graph: edits, constraints, path codes and files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from anima.design.graph import ADD_JOINT, DEL_JOINT, NO_CHANGE, Design, DesignSpace, make_design, random_design
from anima.errors import ConfigError, MalformedFileError

SPACE = DesignSpace(plane="xz", max_depth=4, max_children=3, max_nodes=20)


def biped() -> Design:
    return make_design(SPACE, [(0, [0.2, 0, -0.3]), (0, [-0.2, 0, -0.3])])


def test_add_joint_inherits_attributes_and_takes_lowest_free_slot():
    d = biped()
    acts = np.array([NO_CHANGE, ADD_JOINT, NO_CHANGE])
    e = d.apply_skeleton(acts)
    assert e.num_nodes == 4
    child = e.children(1)
    assert len(child) == 1
    np.testing.assert_allclose(e.attrs[child[0]], d.attrs[1])
    assert e.slot[child[0]] == 1
    # root adds a third child in slot 3
    f = e.apply_skeleton(np.array([ADD_JOINT, 0, 0, 0]))
    assert sorted(f.slot[c] for c in f.children(0)) == [1, 2, 3]


def test_delete_only_leaves_never_root_never_last_joint():
    d = biped().apply_skeleton(np.array([0, ADD_JOINT, 0]))  # node 1 now has a child
    mask = d.action_mask()
    assert not mask[0, DEL_JOINT]  # root
    assert not mask[1, DEL_JOINT]  # has a child
    assert mask[2, DEL_JOINT] and mask[3, DEL_JOINT]  # leaves
    # an invalid delete is a no-change
    assert d.apply_skeleton(np.array([DEL_JOINT, DEL_JOINT, 0, 0])).num_nodes == d.num_nodes
    # deleting every leaf of a one-joint design keeps the last joint
    one = make_design(SPACE, [(0, [0, 0, -0.3])])
    assert one.apply_skeleton(np.array([0, DEL_JOINT])).num_joints == 1
    two = biped()
    assert two.apply_skeleton(np.array([0, DEL_JOINT, DEL_JOINT])).num_joints == 1


def test_depth_children_and_node_limits():
    d = make_design(SPACE, [(0, [0, 0, -0.3])])
    for _ in range(10):
        d = d.apply_skeleton(np.full(d.num_nodes, ADD_JOINT))
        assert d.num_nodes <= SPACE.max_nodes
        assert int(d.depth().max()) <= SPACE.max_depth - 1
        assert int(d.num_children().max()) <= SPACE.max_children
    assert d.num_nodes == SPACE.max_nodes
    assert not d.action_mask()[:, ADD_JOINT].any()


def test_codes_are_paths_stable_under_sibling_deletion():
    d = biped().apply_skeleton(np.array([0, ADD_JOINT, ADD_JOINT]))
    codes = dict(zip(d.codes().tolist(), range(d.num_nodes), strict=True))
    base = SPACE.max_children + 1
    assert set(codes) == {0, 1, 2, 1 * base + 1, 2 * base + 1}
    leaf = codes[1 * base + 1]
    acts = np.zeros(d.num_nodes, int)
    acts[leaf] = DEL_JOINT
    e = d.apply_skeleton(acts)
    assert set(e.codes().tolist()) == {0, 1, 2, 2 * base + 1}
    assert max(e.codes()) < SPACE.num_codes


def test_attributes_clipped_and_mapped_within_bounds():
    d = biped().apply_attributes(np.full((3, SPACE.attr_dim), 10.0))
    assert d.attrs.max() == 1.0
    for z in d.attrs:
        p = SPACE.physical(z)
        assert SPACE.radius_min <= p["radius"] <= SPACE.radius_max
        assert SPACE.gear_min <= p["gear"] <= SPACE.gear_max
        assert np.linalg.norm(p["bone"]) >= SPACE.min_bone - 1e-9
    zero = np.zeros(SPACE.attr_dim)
    assert np.linalg.norm(SPACE.bone_vector(zero)) == pytest.approx(SPACE.min_bone)


def test_json_round_trip_and_malformed(tmp_path):
    d = random_design(SPACE, np.random.default_rng(0), 5, start=biped())
    d.save_json(tmp_path / "d.json")
    e = Design.load_json(tmp_path / "d.json")
    assert e.parent == d.parent and e.slot == d.slot
    np.testing.assert_allclose(e.attrs, d.attrs, atol=1e-6)
    bad = {"space": {}, "parent": [0, 0], "slot": [0, 1], "attrs": [[0] * 4] * 2}
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(MalformedFileError):
        Design.load_json(tmp_path / "bad.json")
    (tmp_path / "junk.json").write_text("not json")
    with pytest.raises(MalformedFileError):
        Design.load_json(tmp_path / "junk.json")


def test_bad_space_rejected():
    with pytest.raises(ConfigError):
        DesignSpace(plane="yz")
    with pytest.raises(ConfigError):
        DesignSpace(radius_min=0.1, radius_max=0.05)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize("plane", ["xz", "xy", "3d"])
def test_siblings_added_together_are_spread_apart(plane):
    """Children added in one step inherit the parent's attributes but never its exact bone: slot 1 goes on
    along it, slots 2 and 3 tilt +-40 deg, so no two siblings start as coincident capsules."""
    space = DesignSpace(plane=plane, max_depth=4, max_children=3, max_nodes=20)
    d = make_design(space, [(0, [0, 0, -0.3] if plane != "xy" else [-0.3, 0, 0])])
    for _ in range(3):
        d = d.apply_skeleton(np.full(d.num_nodes, ADD_JOINT))
    bones = [space.bone_vector(z) for z in d.attrs]
    pairs = 0
    for p in range(d.num_nodes):
        kids = d.children(p)
        for i, a in enumerate(kids):
            for b in kids[i + 1:]:
                assert _angle(bones[a], bones[b]) > 30.0, (p, a, b)
                pairs += 1
        for k in kids:
            if p > 0 and d.slot[k] == 1:
                assert _angle(bones[k], bones[p]) < 1e-3  # slot 1 continues its parent's bone
    assert pairs >= 5
