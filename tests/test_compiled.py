"""The compiled primitives: the random stream the kernels carry, and the chain's frame poses against
pinocchio."""

from __future__ import annotations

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


def test_ordered_keys_order_as_the_floats_and_give_them_back() -> None:
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0.0, 10.0, 300), rng.normal(0.0, 1e-300, 50), 2.0 ** rng.integers(-1070, 1020, 50),
                        [0.0, -0.0, np.inf, -np.inf, 5e-324, -5e-324, np.finfo(float).max]])
    keys = np.array([compiled.ordered_key(float(v)) for v in x])
    back = np.array([compiled.from_ordered_key(int(k)) for k in keys])
    assert back.tobytes() == x.tobytes()  # bit for bit, -0.0 included
    order = np.lexsort((~np.signbit(x), x))  # ascending, -0.0 before 0.0
    k, v = keys[order], x[order]
    assert np.all(k[1:] >= k[:-1])  # a minimum of keys is the key of the minimum
    assert np.all(k[1:][v[1:] > v[:-1]] > k[:-1][v[1:] > v[:-1]])
    assert compiled.ordered_key(-0.0) < compiled.ordered_key(0.0)


def test_chain_frames_are_pinocchio_joint_placements() -> None:
    robot = RobotModel(load_description("panda"))
    group = robot.group()
    q_full = robot.neutral()
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q_full)
    chain = group_chain(robot.model, data, group)
    T = np.empty((len(chain.joint_ids) + 1, 12))
    A = np.empty(12)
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
