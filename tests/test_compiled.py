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


def _splitmix_reference(seed: int, attempt: int, stream: int) -> list[int]:
    """SplitMix64 on Python ints: the key folded from the three words, then its next four outputs."""
    mask = (1 << 64) - 1

    def mix(z: int) -> int:
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return z ^ (z >> 31)

    golden = 0x9E3779B97F4A7C15
    key = mix((seed + golden) & mask)
    key = mix(((key ^ attempt) + golden) & mask)
    key = mix(((key ^ stream) + golden) & mask)
    out = []
    for _ in range(4):
        key = (key + golden) & mask
        out.append(mix(key))
    return out


def test_a_stream_is_seeded_by_splitmix64_from_the_seed_the_attempt_and_the_stream() -> None:
    # SplitMix64's first output from 0 (the reference value of its authors' generator)
    assert int(compiled._mix(np.uint64(0x9E3779B97F4A7C15))) == 0xE220A8397B1DCDAF
    seen = set()
    for seed, attempt, stream in [(0, 0, 0), (0, 0, 1), (0, 1, 0), (1, 0, 0), (2**64 - 1, 3, 1), (12345, 2, 0)]:
        state = np.zeros(4, dtype=np.uint64)
        compiled.seed_stream(state, np.uint64(seed), attempt, stream)
        assert [int(v) for v in state] == _splitmix_reference(seed, attempt, stream)
        assert state.any()  # a xoshiro state is never all zero
        seen.add(state.tobytes())
    assert len(seen) == 6  # each word changes the stream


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


def _old_order_poses(q: np.ndarray, W: np.ndarray, joint_terms: np.ndarray, joint_links: np.ndarray) -> np.ndarray:
    """The frame poses with the sums in the order of the kernels' first forward kinematics (per joint
    A = (C + s K1) + c1 K2, then each entry (p0 a + p1 a') + p2 a'' (+ the parent's translation)),
    in numpy's one-rounding-per-operation arithmetic."""
    T = np.zeros((joint_terms.shape[0] + 1, 12))
    T[0, [0, 5, 10]] = 1.0
    for k in range(joint_terms.shape[0]):
        col = joint_links[k, 1]
        if joint_links[k, 2]:
            A = joint_terms[k, 0] + q[col] * joint_terms[k, 3]
        else:
            A = (joint_terms[k, 0] + W[0, col] * joint_terms[k, 1]) + W[1, col] * joint_terms[k, 2]
        P = T[joint_links[k, 0]]
        for r in range(3):
            row = (P[4 * r] * A[0:4] + P[4 * r + 1] * A[4:8]) + P[4 * r + 2] * A[8:12]
            row[3] += P[4 * r + 3]
            T[k + 1, 4 * r:4 * r + 4] = row
    return T


@pytest.mark.parametrize(("robot_name", "group_name"), [("panda", None), ("panda", "arm_and_hand"), ("so101", None)])
def test_chain_poses_are_the_same_sums_bit_for_bit(robot_name: str, group_name: str | None) -> None:
    """The same sines give the same poses bit for bit as the first forward kinematics' order of sums (the
    compiled IK keeps its iterations that way), and chain_frames is chain_poses of `sines`; arm_and_hand
    has a prismatic joint and 8 values (one whole vector of sines)."""
    robot = RobotModel(load_description(robot_name))
    group = robot.group(group_name) if group_name else robot.group()
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.neutral())
    chain = group_chain(robot.model, data, group)
    T = np.empty((len(chain.joint_ids) + 1, 12))
    T2 = np.empty_like(T)
    W = compiled.sine_scratch(group.dof)
    for qg in np.random.default_rng(4).uniform(group.lower, group.upper, size=(50, group.dof)):
        compiled.libm_sines(qg, W)
        compiled.chain_poses(qg, chain.joint_terms, chain.joint_links, T, W)
        np.testing.assert_array_equal(T, _old_order_poses(qg, W, chain.joint_terms, chain.joint_links))
        compiled.chain_frames(qg, chain.joint_terms, chain.joint_links, T2, W)
        np.testing.assert_allclose(T2, T, rtol=0.0, atol=1e-14)
        compiled.chain_poses(qg, chain.joint_terms, chain.joint_links, T, W)  # W holds sines() now
        np.testing.assert_array_equal(T2, T)
