"""The array helpers of anima.sim.frames that take a numpy fast path: on numpy arrays they compute what the
array-API call computes, bit for bit (the env's numbers depend on it), on torch tensors the same values
through torch, and the results depend on the inputs (hand examples)."""

import numpy as np
import pytest
import torch

from anima.sim import frames


@pytest.fixture
def values():
    return np.random.default_rng(3).standard_normal((5, 4, 3))


def test_total_is_the_sum_over_the_axes(values):
    assert frames.total(np.array([[1.0, 2.0], [3.0, 4.0]]), axis=-1).tolist() == [3.0, 7.0]
    for axis in (-1, 0, (-2, -1)):
        assert np.array_equal(frames.total(values, axis=axis), np.sum(values, axis=axis))
        assert np.allclose(frames.total(torch.tensor(values), axis=axis).numpy(), np.sum(values, axis=axis))


def test_cumulative_total_runs_along_the_axis(values):
    assert frames.cumulative_total(np.array([1.0, 2.0, 4.0]), axis=0).tolist() == [1.0, 3.0, 7.0]
    assert np.array_equal(frames.cumulative_total(values, axis=0), np.cumulative_sum(values, axis=0))
    assert np.allclose(frames.cumulative_total(torch.tensor(values), axis=0).numpy(), np.cumsum(values, axis=0))


def test_stack_puts_the_parts_on_a_new_first_axis(values):
    parts = list(values)
    assert np.array_equal(frames.stack(parts), values)
    assert np.array_equal(frames.stack([torch.tensor(p) for p in parts]).numpy(), values)


def test_cast_and_concat_as_give_new_arrays_of_the_dtype():
    flags = np.array([True, False, True])
    cast = frames.cast(flags, np.float64)
    assert cast.dtype == np.float64 and cast.tolist() == [1.0, 0.0, 1.0]
    assert frames.cast(torch.tensor(flags), torch.float32).tolist() == [1.0, 0.0, 1.0]
    parts = [np.array([[0.1], [0.2]]), np.array([[1.0, 2.0], [3.0, 4.0]])]
    joined = frames.concat_as(parts, axis=1, dtype=np.float32)
    assert joined.dtype == np.float32
    assert np.array_equal(joined, np.concatenate(parts, axis=1).astype(np.float32))
    on_torch = frames.concat_as([torch.tensor(p) for p in parts], axis=1, dtype=torch.float32)
    assert on_torch.dtype == torch.float32 and np.array_equal(on_torch.numpy(), joined)


def test_zero_rows_zeroes_exactly_the_masked_rows():
    mask = np.array([False, True, False])
    x = np.arange(6.0).reshape(3, 2)
    assert frames.zero_rows(x.copy(), mask).tolist() == [[0.0, 1.0], [0.0, 0.0], [4.0, 5.0]]
    assert frames.zero_rows(np.array([1.0, 2.0, 3.0]), mask).tolist() == [1.0, 0.0, 3.0]
    assert frames.zero_rows(x.copy(), ~mask | True).tolist() == [[0.0, 0.0]] * 3
    assert frames.zero_rows(torch.tensor(x), torch.tensor(mask)).tolist() == [[0.0, 1.0], [0.0, 0.0], [4.0, 5.0]]


def test_components_are_the_last_axis_first_and_contiguous(values):
    moved = frames.components(values)
    assert moved.shape == (3, 5, 4) and moved.flags.c_contiguous
    assert np.array_equal(moved[2], values[..., 2])
    assert np.array_equal(frames.components(torch.tensor(values)).numpy(), moved)


def test_gather_takes_the_indexed_entries_along_the_axis(values):
    index = np.array([2, 0, 2])
    assert np.array_equal(frames.gather(values, index, axis=1), values[:, index])
    assert np.array_equal(frames.gather(values, index, axis=-2), values[..., index, :])
    on_torch = frames.gather(torch.tensor(values), torch.tensor(index), axis=-2)
    assert np.array_equal(on_torch.numpy(), values[..., index, :])


def test_total_over_a_short_last_axis_adds_in_numpys_order():
    """Sums whose bits depend on the order of the additions: 1e16 + 1 - 1e16 is 0 from the left."""
    x = np.array([[[1e16, 1.0, -1e16, 1.0]] * 2] * 2)
    assert frames.total(x, axis=-1).tolist() == np.sum(x, axis=-1).tolist() == [[1.0, 1.0]] * 2


def test_constant_is_made_once_per_kind_of_array():
    like = np.zeros(2, np.float32)
    signs = frames.constant((1.0, -1.0), like)
    assert signs.dtype == np.float32 and signs.tolist() == [1.0, -1.0]
    assert frames.constant((1.0, -1.0), like) is signs
    on_torch = frames.constant((1.0, -1.0), torch.zeros(2, dtype=torch.float64))
    assert on_torch.dtype == torch.float64 and on_torch.tolist() == [1.0, -1.0]


def test_reversed_components_and_dehead_on_both_kinds():
    q = np.array([[1.0, 2.0, 3.0, 4.0]])
    assert frames.reversed_components(q).tolist() == [[4.0, 3.0, 2.0, 1.0]]
    assert frames.reversed_components(torch.tensor(q)).tolist() == [[4.0, 3.0, 2.0, 1.0]]
    quats = np.random.default_rng(5).standard_normal((6, 4))
    quats /= np.linalg.norm(quats, axis=-1, keepdims=True)
    swing = frames.dehead(quats)
    assert np.allclose(swing[:, 3], 0.0, atol=1e-12) and np.all(swing[:, 0] >= 0)  # no twist left, w >= 0
    assert np.allclose(frames.dehead(torch.tensor(quats)).numpy(), swing, atol=1e-12)


def test_lookup_takes_the_rows_at_an_index_of_any_shape(values):
    index = np.array([[2, 0], [4, 4]])
    assert np.array_equal(frames.lookup(values, index), values[index]) and frames.lookup(values, index).shape == (
        2, 2, 4, 3)
    assert np.array_equal(frames.lookup(values, np.array([1])), values[1:2])
    assert np.array_equal(frames.lookup(torch.tensor(values), torch.tensor(index)).numpy(), values[index])
