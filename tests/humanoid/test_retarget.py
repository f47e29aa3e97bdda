import numpy as np

from anima.humanoid import ground, load_preset, retarget


def test_retarget_onto_scaled_skeleton_scales_everything(walk):
    small = walk.skeleton.scaled(0.9)
    moved = retarget(walk, small)
    assert np.allclose(moved.global_positions(), 0.9 * walk.global_positions(), atol=1e-9)


def test_retarget_copies_angles_by_dof_name(walk):
    target = load_preset("cmu08")
    moved = retarget(walk, target)
    src = walk.skeleton.dof_names.index("lfemur_x")
    dst = target.dof_names.index("lfemur_x")
    assert np.array_equal(moved.angles[:, dst], walk.angles[:, src])
    assert "lowerback_x" not in target.dof_names  # locked in the thesis humanoid


def test_ground_puts_lowest_joint_at_clearance(walk):
    g = ground(walk, clearance=0.02)
    assert g.global_positions()[..., 2].min() == np.float64(0.02) or np.isclose(
        g.global_positions()[..., 2].min(), 0.02)
