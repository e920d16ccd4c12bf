"""The compiled primitives: the random stream the kernels carry, the sines and cosines against the C
library's, and the chain's frame poses against pinocchio."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from manipctl import compiled
from manipctl.robot.chain import group_chain
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description


def test_the_random_stream_is_xoshiro256starstar() -> None:
    # the reference sequence of xoshiro256** from the state (1, 2, 3, 4)
    state = np.array([1, 2, 3, 4], dtype=np.uint64)
    assert [int(compiled._next(state)) for _ in range(10)] == [
        11520, 0, 1509978240, 1215971899390074240, 1216172134540287360, 607988272756665600,
        16172922978634559625, 8476171486693032832, 10595114339597558777, 2904607092377533576]
    draws = np.array([compiled.uniform(state) for _ in range(20_000)])
    assert np.all((draws >= 0.0) & (draws < 1.0))
    assert abs(draws.mean() - 0.5) < 0.01 and abs(draws.var() - 1.0 / 12.0) < 0.005
    # seeded from the caller's generator: the same seed, the same stream
    first = compiled.random_state(np.random.default_rng(7))
    assert np.array_equal(first, compiled.random_state(np.random.default_rng(7)))
    assert not np.array_equal(first, compiled.random_state(np.random.default_rng(8)))


def test_chain_frames_are_pinocchio_joint_placements() -> None:
    robot = RobotModel(load_description("panda"))
    group = robot.group()
    q_full = robot.neutral()
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q_full)
    chain = group_chain(robot.model, data, group)
    T = np.empty((len(chain.joint_ids) + 1, 12))
    A = compiled.sine_scratch(group.dof)
    rng = np.random.default_rng(3)
    for qg in rng.uniform(group.lower, group.upper, size=(20, group.dof)):
        q_full[group.q_indices] = qg
        pin.forwardKinematics(robot.model, data, q_full)
        compiled.chain_frames(qg, chain.joint_terms, chain.joint_links, T, A)
        assert np.allclose(T[0].reshape(3, 4), np.eye(4)[:3])
        for k, joint in enumerate(chain.joint_ids):
            assert np.allclose(T[k + 1].reshape(3, 4), data.oMi[joint].homogeneous[:3], atol=1e-12)


@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64,
                                  np.random.MT19937])
def test_the_random_state_is_the_full_range_integer_draw(bits: type[np.random.BitGenerator]) -> None:
    for seed in range(50):
        a, b = np.random.Generator(bits(seed)), np.random.Generator(bits(seed))
        state = compiled.random_state(a)
        expected = b.integers(0, np.iinfo(np.uint64).max, size=4, dtype=np.uint64, endpoint=True)
        assert state.dtype == np.uint64 and np.array_equal(state, expected)
        assert a.random() == b.random()  # the caller's stream goes on from the same place


def _sines(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """compiled.sines of every value of x, taken 11 at a time (a scratch of two vectors, the padding used)."""
    s, c1 = np.empty_like(x), np.empty_like(x)
    W = compiled.sine_scratch(11)
    for i in range(0, x.shape[0], 11):
        q = np.ascontiguousarray(x[i:i + 11])
        compiled.sines(q, W)
        s[i:i + 11], c1[i:i + 11] = W[0, :q.shape[0]], W[1, :q.shape[0]]
    return s, c1


def test_the_sines_are_the_c_librarys_within_1e_15() -> None:
    """The bound the sphere checker's soundness rests on (`compiled.chain_frames`): a dense grid over
    [-4 pi, 4 pi] (every Panda and UR joint range), random angles up to the polynomials' bound, the
    multiples of pi / 2 where the reduction cancels most, and angles past the bound (the C library's own)."""
    rng = np.random.default_rng(0)
    bound = compiled.SINCOS_BOUND
    k = np.arange(-20861.0, 20862.0)
    near = (k[:, None] * (math.pi / 2) + np.array([-1e-12, 0.0, 1e-12, math.pi / 4])[None, :]).ravel()
    x = np.concatenate([np.linspace(-4 * math.pi, 4 * math.pi, 400_001), rng.uniform(-bound, bound, 200_000),
                        near[np.abs(near) <= bound], [0.0, -0.0, 5e-324, 1e-300, bound, -bound]])
    s, c1 = _sines(x)
    ref_s = np.array([math.sin(v) for v in x])
    ref_c1 = np.array([1.0 - math.cos(v) for v in x])
    assert np.abs(s - ref_s).max() < 1e-15
    assert np.abs(c1 - ref_c1).max() < 1e-15
    assert np.all(np.abs(s) <= 1.0) and np.all((c1 >= 0.0) & (c1 <= 2.0))
    far = np.array([np.nextafter(bound, np.inf), -40000.0, 1e6, 1e300, math.inf, -math.inf, math.nan])
    s, c1 = _sines(far)
    np.testing.assert_array_equal(s, [math.sin(v) if math.isfinite(v) else math.nan for v in far])
    np.testing.assert_array_equal(c1, [1.0 - math.cos(v) if math.isfinite(v) else math.nan for v in far])


def test_the_sines_want_their_scratch() -> None:
    with pytest.raises(ValueError, match="sine_scratch"):
        compiled.sines(np.zeros(9), compiled.sine_scratch(7))
