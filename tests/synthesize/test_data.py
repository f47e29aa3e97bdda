"""Protocol rules on hand-made clip lists, windows, normalization; the real splits when the data is here."""

from __future__ import annotations

import numpy as np
import pytest

from anima.synthesize.data import (
    EVAL_STRIDE,
    FUTURE,
    PAST,
    Clip,
    Normalizer,
    assign_clips,
    eval_windows,
    subject_of,
    window_count,
)

TRAIN = ["02_01", "02_04", "05_01", "05_03", "09_12", "16_11", "16_12", "49_01", "49_03", "105_02", "105_17"]
TEST = ["05_11", "07_05", "10_04", "16_15", "35_01"]
LONG = 200


def _frames(short=()):
    return {c: (50 if c in short else LONG) for c in TRAIN + TEST}


def test_subject_parsing():
    assert subject_of("105_31") == "105"
    assert subject_of("07_05") == "07"
    with pytest.raises(ValueError, match="SS_TT"):
        subject_of("walk")


def test_cross_tests_unseen_subjects_and_validates_on_held_out_subjects():
    roles = assign_clips("cross", TRAIN, TEST, _frames())
    assert roles["test"] == ["07_05", "10_04", "35_01"]
    assert roles["val"] == ["02_01", "02_04", "49_01", "49_03"]
    assert not {subject_of(c) for c in roles["train"]} & {"02", "49", "07", "10", "35"}


def test_mix_tests_seen_subjects_and_validates_on_every_fifth_usable_take():
    roles = assign_clips("mix", TRAIN, TEST, _frames(short={"02_01"}))
    assert roles["test"] == ["05_11", "16_15"]
    usable = [c for c in TRAIN if c != "02_01"]
    assert roles["val"] == [usable[4], usable[9]]
    assert set(roles["train"]) == set(TRAIN) - set(roles["val"])
    with pytest.raises(ValueError, match="protocol"):
        assign_clips("h36m", TRAIN, TEST, _frames())


def test_window_count_needs_p_plus_f_feature_frames():
    assert window_count(PAST + FUTURE, 1) == 0  # frame 0 gives no velocity
    assert window_count(PAST + FUTURE + 1, EVAL_STRIDE) == 1
    assert window_count(PAST + FUTURE + 1 + EVAL_STRIDE, EVAL_STRIDE) == 2


def test_eval_windows_are_consecutive_slices_every_stride():
    seq = np.arange(120 * 2, dtype=np.float32).reshape(120, 2)
    wins, names = eval_windows([Clip("a_1", seq, np.zeros(3), 0.0)])
    assert names == ["a_1 @0", "a_1 @15", "a_1 @30"]
    np.testing.assert_array_equal(wins[1], seq[15:105])


def test_normalizer_standardizes_and_inverts():
    rng = np.random.default_rng(0)
    feats = rng.normal(3.0, 2.0, size=(500, 3)).astype(np.float32)
    feats[:, 2] = 1.0  # a hinge that never moves
    norm = Normalizer.fit([Clip("a_1", feats, np.zeros(3), 0.0)])
    z = norm.encode(feats)
    np.testing.assert_allclose(z[:, :2].mean(0), 0.0, atol=1e-4)
    np.testing.assert_allclose(z[:, :2].std(0), 1.0, atol=1e-4)
    np.testing.assert_allclose(z[:, 2], 0.0)  # floored std, no division by 0
    np.testing.assert_allclose(norm.decode(z), feats, atol=1e-5)
    again = Normalizer.from_dict(norm.to_dict())
    np.testing.assert_array_equal(again.std, norm.std)


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["mix", "cross"])
def test_real_protocols_partition_the_clips(data_dir, protocol):
    from anima.synthesize.data import load_protocol

    data = load_protocol(protocol, data_dir / "mocap" / "cmu_amc_large")
    names = {role: {c.name for c in clips} for role, clips in data.clips.items()}
    assert not names["train"] & names["val"] and not names["train"] & names["test"]
    train_subjects = {subject_of(c) for c in names["train"]}
    test_subjects = {subject_of(c) for c in names["test"]}
    assert (test_subjects <= train_subjects) if protocol == "mix" else not (test_subjects & train_subjects)
    assert data.dim == 38 and len(data.test_windows) > 0 and len(data.val_windows) > 0
