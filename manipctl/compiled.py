"""The compiled (numba) primitives every compiled module builds on: the compile options and the on-disk
cache, arrays passed without reference counting, a random stream the kernels carry, and the poses of a
kinematic chain's frames. The sphere checker's kernels (`manipctl.planning.kernels`), the compiled
RRTConnect (`manipctl.planning.rrtc`) and the compiled IK search (`manipctl.robot.ik_kernels`) use them;
this module sits below both robot/ and planning/ and imports nothing of manipctl but its cache directory.

A chain (the arrays `joint_terms`, `joint_links` built by `manipctl.robot.chain`): joints in topological
order, each joint's transform in its parent frame A(q) = C + sin(q) K1 + (1 - cos(q)) K2 + q K3, see
`manipctl.planning.kernels` for the array layout.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
from numba import njit
from numba.core import cgutils, types
from numba.core import config as numba_config
from numba.extending import intrinsic

from manipctl.cache import cache_dir

Array = np.ndarray
F = TypeVar("F", bound=Callable[..., Any])
_NUMBA: Any = numba_config  # its options are set at import, from the environment: untyped


COMPILED_SOURCES = ("compiled.py", "planning/convex.py", "planning/kernels.py", "planning/rrtc.py",
                    "robot/ik_kernels.py")
"""Every module of the package with compiled functions (paths in the package); a test keeps it complete."""


def compiled_cache(package: Path, sources: Sequence[str] = COMPILED_SOURCES) -> Path:
    """Where the compiled functions are cached: a directory named by the contents of all of `sources`
    (under numba's NUMBA_CACHE_DIR when set, else manipctl's cache directory).

    Why: numba checks a cached function against its own file only, but a kernel has the helpers it calls
    from other files compiled into it (`rrtc.search` holds `_verdict`), so a change of kernels.py alone
    would leave rrtc's cached search running the old code. Keyed by every compiled file, a change of
    any of them compiles everything anew."""
    digest = hashlib.sha256()
    for name in sources:
        digest.update(name.encode() + b"\0" + (package / name).read_bytes())
    base = Path(_NUMBA.CACHE_DIR) if _NUMBA.CACHE_DIR else cache_dir() / "numba"
    return base / digest.hexdigest()[:20]


CACHE = str(compiled_cache(Path(__file__).resolve().parent))
"""Where this process's compiled functions are cached (see `compiled_cache`)."""


def _jit(fn: F, **options: Any) -> F:
    # numba picks a function's cache directory when it is decorated, from its CACHE_DIR option: set
    # for the decoration only, so nothing else in the process caches there
    saved = _NUMBA.CACHE_DIR
    _NUMBA.CACHE_DIR = CACHE
    try:
        return cast(F, njit(cache=True, nogil=True, **options)(fn))
    finally:
        _NUMBA.CACHE_DIR = saved


def kernel(fn: F) -> F:
    """Compile `fn` with the options of every kernel (cached, nogil); typed so that mypy keeps the Python
    signature."""
    return _jit(fn)


def leaf(fn: F) -> F:
    """Compile `fn` as `kernel`, inlined at numba's level into its callers. Why: a call that passes arrays
    updates the reference count of each (atomics), which cost more than a small helper's work (measured: 27
    vs 10 ns a grid lookup)."""
    return _jit(fn, inline="always")


@intrinsic
def _borrow(typingctx: Any, arr: Any) -> Any:
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        source = context.make_array(arr)(context, builder, value=args[0])
        view = context.make_array(arr)(context, builder)
        null = cast(Any, cgutils).get_null_value
        view.meminfo = null(view.meminfo.type)
        view.parent = null(view.parent.type)
        view.nitems = source.nitems
        view.itemsize = source.itemsize
        view.data = source.data
        view.shape = source.shape
        view.strides = source.strides
        return view._getvalue()

    return arr(arr), codegen


borrowed = cast(Callable[[Array], Array], _borrow)
"""The same array without a reference count (compiled code only). Every compiled call that passes arrays
increments and decrements each one's count (an atomic operation); the per-state verdict takes 26
arrays, and the counting was ~30 % of a state's cost (measured on MBM edge states: 1.8 -> 1.3 us). For arrays that
outlive the borrowed view: a kernel's own arguments (its caller holds them), or a local array borrowed
in the call it is passed to."""


def _bitcast(name: str, source: Any, target: Any) -> Any:
    """An intrinsic `name` that reinterprets a `source` value's bits as a `target` value (both 64 bits)."""

    def reinterpret(typingctx: Any, x: Any) -> Any:
        if x != source:
            return None

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.bitcast(args[0], context.get_value_type(target))

        return target(source), codegen

    reinterpret.__name__ = reinterpret.__qualname__ = name
    return intrinsic(reinterpret)


_float_bits = _bitcast("_float_bits", types.float64, types.int64)
_bits_float = _bitcast("_bits_float", types.int64, types.float64)
_float_to_bits = cast(Callable[[float], int], _float_bits)
_bits_to_float = cast(Callable[[int], float], _bits_float)
_LOW_BITS = 0x7FFFFFFFFFFFFFFF


@leaf
def _ordered_key(x: float) -> int:
    b = _float_to_bits(x)
    return b ^ ((b >> 63) & _LOW_BITS)


@leaf
def _from_ordered_key(k: int) -> float:
    return _bits_to_float(k ^ ((k >> 63) & _LOW_BITS))


ordered_key = cast(Callable[[float], int], _ordered_key)
"""An int64 that orders as the float64 `x` does (compiled code only; -0.0 just below 0.0, nan above inf or
below -inf by its sign). Why: without fast-math the compiler keeps a float minimum over a loop in order,
one element after the other, while an integer minimum runs in vector registers (AVX-512: 8 a step);
`from_ordered_key` gives the float back bit for bit."""
from_ordered_key = cast(Callable[[int], float], _from_ordered_key)
"""The float64 of an `ordered_key` (compiled code only)."""


# --- the random stream ----------------------------------------------------------------------------------
# xoshiro256** (Blackman & Vigna), its state in a small array the kernels carry. Handing a kernel the
# caller's numpy Generator instead costs ~10 us a call (numba unboxes it through ctypes), and a search
# returns to Python and resumes several times.
_UINT64_MAX = int(np.iinfo(np.uint64).max)
_RAW_UINT64 = (np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64)
"""Bit generators whose raw outputs are their 64-bit draws."""


def random_state(rng: np.random.Generator) -> Array:
    """A xoshiro256** state (4,) uint64 drawn from `rng` (never all zero): 4 draws of
    `rng.integers(0, 2**64 - 1, dtype=uint64, endpoint=True)`. That full range takes one 64-bit output
    of the bit generator per draw, which for the generators in _RAW_UINT64 is a raw output: read that way,
    the state and the generator's stream afterwards are the same, in 1 us instead of 14 (twice a plan).
    The all-zero test runs on Python ints (0.1 us; numpy's `any` takes ~1)."""
    bits = rng.bit_generator
    if isinstance(bits, _RAW_UINT64):
        state: Array = bits.random_raw(4)  # (4,) uint64
    else:
        state = rng.integers(0, _UINT64_MAX, size=4, dtype=np.uint64, endpoint=True)
    if not any(state.tolist()):
        state[0] = 1
    return state


@leaf
def _rotl(x: np.uint64, k: int) -> np.uint64:
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@leaf
def _next(state: Array) -> np.uint64:
    """The next 64 bits of the xoshiro256** stream in `state` (advanced)."""
    result = _rotl(state[1] * np.uint64(5), 7) * np.uint64(9)
    t = state[1] << np.uint64(17)
    state[2] ^= state[0]
    state[3] ^= state[1]
    state[1] ^= state[2]
    state[0] ^= state[3]
    state[2] ^= t
    state[3] = _rotl(state[3], 45)
    return result


_GOLDEN = 0x9E3779B97F4A7C15
"""SplitMix64's increment (2**64 / the golden ratio, odd)."""


@leaf
def _mix(z: np.uint64) -> np.uint64:
    """SplitMix64's output function (Steele, Lea and Flood 2014; Stafford's mix 13): a bijection of the
    64-bit words that spreads every input bit over the output."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@leaf
def seed_stream(state: Array, seed: np.uint64, attempt: int, stream: int) -> None:
    """Seed the xoshiro256** state (4,) uint64 from a plan's `seed`, its `attempt` and the `stream` (one per
    use: the search, the shortcutting): the three words are folded into one key by SplitMix64's mix, and
    the state is SplitMix64's next four outputs from that key, the seeding xoshiro's authors recommend.
    Four consecutive outputs of a bijection are never all zero, which xoshiro's state must not be.

    Why not a numpy Generator of the seed: building one (SeedSequence, PCG64) and drawing the states cost
    ~10 us a plan with warm caches and ~110 us right after a world's checker was built, when numpy's code
    and data have left the caches (measured on MotionBenchMaker queries), against nothing here: the kernel
    seeds its stream on its first call."""
    golden = np.uint64(_GOLDEN)
    key = _mix(seed + golden)
    key = _mix((key ^ np.uint64(attempt)) + golden)
    key = _mix((key ^ np.uint64(stream)) + golden)
    for k in range(4):
        key += golden
        state[k] = _mix(key)


@leaf
def uniform(state: Array) -> float:
    """A uniform draw in [0, 1) from the stream in `state` (the top 53 bits)."""
    return float(_next(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# --- the sines and cosines of a configuration --------------------------------------------------------------
# math.sin and math.cos compile to calls of the C library (numba has no vector math library here): with one
# call of sincos per joint they were ~160 of the ~265 ns of a Panda's frame poses. The polynomials below take
# all of a configuration's angles at once, in a loop the compiler turns into AVX-512 instructions (8 angles a
# vector), ~35 ns for the 7 joints.
_PIO2_HI = float.fromhex("0x1.921fb544p+0")
"""pi / 2 truncated to 33 significant bits: k * _PIO2_HI is exact for |k| < 2**20."""
_PIO2_MID = float.fromhex("0x1.0b4611a6p-34")
"""The next 33 bits of pi / 2 (k * _PIO2_MID is exact as well)."""
_PIO2_LO = float.fromhex("0x1.3198a2e037073p-69")
"""pi / 2 - _PIO2_HI - _PIO2_MID rounded to double: the three sum to pi / 2 within 2e-37."""
_TWO_OVER_PI = 2.0 / math.pi
_ROUND = 6755399441055744.0
"""1.5 * 2**52: x + _ROUND - _ROUND rounds x to the nearest integer (|x| < 2**51)."""
SINCOS_BOUND = 32768.0
"""Angles [rad] up to this magnitude take the polynomials (the quadrant k stays below 2**15, far inside the
exact range of the reduction); larger ones and non-finite ones take math.sin and math.cos."""
# Taylor coefficients (-1)**j / (2j + 1)! and (-1)**j / (2j)!: on |r| <= pi / 4 the first term left out is
# below 5e-17 for the sine and 2e-18 for the cosine
_S1, _S2, _S3, _S4, _S5, _S6, _S7 = ((-1.0) ** j / math.factorial(2 * j + 1) for j in range(1, 8))
_C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8 = ((-1.0) ** j / math.factorial(2 * j) for j in range(1, 9))


@leaf
def _sin_cos(x: float) -> tuple[float, float]:
    """sin(x) and cos(x) for |x| <= SINCOS_BOUND, branch-free (anything for larger |x|).

    x = k pi / 2 + r with k the nearest integer to x 2 / pi and |r| <= pi / 4 (Cody-Waite: k times each
    part of pi / 2 is exact, so r carries only the rounding of the last steps); the polynomials
    in r ** 2 are evaluated in Estrin's order (a shorter chain of dependent operations than Horner's), and k's
    quadrant swaps and negates them. Against math.sin and math.cos the error is at most 2.2e-16 (measured on
    3e6 angles; tests/test_compiled.py holds it below 1e-15) on every angle up to the bound."""
    t = x * _TWO_OVER_PI + _ROUND
    kf = t - _ROUND
    r = ((x - kf * _PIO2_HI) - kf * _PIO2_MID) - kf * _PIO2_LO
    k = np.int64(kf)
    z = r * r
    z2 = z * z
    z4 = z2 * z2
    ps = ((_S1 + _S2 * z) + (_S3 + _S4 * z) * z2) + ((_S5 + _S6 * z) + _S7 * z2) * z4
    pc = ((_C1 + _C2 * z) + (_C3 + _C4 * z) * z2) + ((_C5 + _C6 * z) + (_C7 + _C8 * z) * z2) * z4
    sin_r = r + (r * z) * ps
    cos_r = 1.0 + z * pc
    odd = (k & 1) != 0
    s = cos_r if odd else sin_r
    c = sin_r if odd else cos_r
    return s * (1.0 - (k & 2)), c * (1.0 - ((k + 1) & 2))


@leaf
def sine_scratch(dof: int) -> Array:
    """The scratch of `sines` (and `chain_frames`) for configurations of `dof` values: (3, 8 ceil(dof / 8))."""
    return np.empty((3, 8 * ((dof + 7) // 8)))


@leaf
def sines(q: Array, W: Array) -> None:
    """W[0, c], W[1, c] = sin(q[c]), 1 - cos(q[c]) for every c, all at once (W: `sine_scratch`, its row 2
    takes q padded with zeros to whole vectors; the values past q's length are of no use).

    Why the padding: the compiler vectorizes the loop 8 values wide and runs a shorter loop one value at a
    time, so a 7-joint arm would not get a single vector step. Angles beyond SINCOS_BOUND (and non-finite
    ones) are redone with math.sin and math.cos."""
    n = q.shape[0]
    m = W.shape[1]
    if m < n or m % 8 != 0:
        raise ValueError("sines: the scratch must come from sine_scratch")
    for c in range(n):
        x = q[c]
        W[2, c] = x if abs(x) <= SINCOS_BOUND else 0.0
    for c in range(n, m):
        W[2, c] = 0.0
    for c in range(m):
        s, co = _sin_cos(W[2, c])
        W[0, c] = s
        W[1, c] = 1.0 - co
    for c in range(n):
        x = q[c]
        if not abs(x) <= SINCOS_BOUND:
            W[0, c] = math.sin(x)
            W[1, c] = 1.0 - math.cos(x)


@leaf
def libm_sines(q: Array, W: Array) -> None:
    """W[0, c], W[1, c] = sin(q[c]), 1 - cos(q[c]) from math.sin and math.cos (the C library), one call of
    sincos a value: for the compiled IK, whose iterations are kept as they were with the C library's values
    (its frame poses are a few per iteration, not the sphere checker's one per state of every edge)."""
    for c in range(q.shape[0]):
        x = q[c]
        W[0, c] = math.sin(x)
        W[1, c] = 1.0 - math.cos(x)


# --- the poses of a chain's frames -----------------------------------------------------------------------
@leaf
def chain_poses(q: Array, joint_terms: Array, joint_links: Array, T: Array, W: Array) -> None:
    """T[f] (3x4, row-major, 12 values) = pose of frame f in the base frame at group configuration q, from
    the sines and cosines of q already in W (`sines` or `libm_sines`).

    Each joint's transform is built in registers (12 values) and composed with its parent's pose without
    a round trip through memory: the compiler could not tell that the scratch of the joint transform and T
    do not overlap, and reloaded every value after each store. The sums are in the same order as before, so
    the same sines give the same poses bit for bit (measured with the C library's sines: 264 -> 252 ns a
    Panda state)."""
    T[0, :] = 0.0
    T[0, 0] = T[0, 5] = T[0, 10] = 1.0
    for k in range(joint_terms.shape[0]):
        col = joint_links[k, 1]
        if joint_links[k, 2]:
            a, b, u, v = q[col], 0.0, 3, 3
        else:
            a, b, u, v = W[0, col], W[1, col], 1, 2
        a0 = joint_terms[k, 0, 0] + a * joint_terms[k, u, 0] + b * joint_terms[k, v, 0]
        a1 = joint_terms[k, 0, 1] + a * joint_terms[k, u, 1] + b * joint_terms[k, v, 1]
        a2 = joint_terms[k, 0, 2] + a * joint_terms[k, u, 2] + b * joint_terms[k, v, 2]
        a3 = joint_terms[k, 0, 3] + a * joint_terms[k, u, 3] + b * joint_terms[k, v, 3]
        a4 = joint_terms[k, 0, 4] + a * joint_terms[k, u, 4] + b * joint_terms[k, v, 4]
        a5 = joint_terms[k, 0, 5] + a * joint_terms[k, u, 5] + b * joint_terms[k, v, 5]
        a6 = joint_terms[k, 0, 6] + a * joint_terms[k, u, 6] + b * joint_terms[k, v, 6]
        a7 = joint_terms[k, 0, 7] + a * joint_terms[k, u, 7] + b * joint_terms[k, v, 7]
        a8 = joint_terms[k, 0, 8] + a * joint_terms[k, u, 8] + b * joint_terms[k, v, 8]
        a9 = joint_terms[k, 0, 9] + a * joint_terms[k, u, 9] + b * joint_terms[k, v, 9]
        a10 = joint_terms[k, 0, 10] + a * joint_terms[k, u, 10] + b * joint_terms[k, v, 10]
        a11 = joint_terms[k, 0, 11] + a * joint_terms[k, u, 11] + b * joint_terms[k, v, 11]
        p = joint_links[k, 0]
        o = k + 1
        for r in range(3):
            p0, p1, p2, p3 = T[p, 4 * r], T[p, 4 * r + 1], T[p, 4 * r + 2], T[p, 4 * r + 3]
            T[o, 4 * r] = p0 * a0 + p1 * a4 + p2 * a8
            T[o, 4 * r + 1] = p0 * a1 + p1 * a5 + p2 * a9
            T[o, 4 * r + 2] = p0 * a2 + p1 * a6 + p2 * a10
            T[o, 4 * r + 3] = (p0 * a3 + p1 * a7 + p2 * a11) + p3


@kernel
def chain_frames(q: Array, joint_terms: Array, joint_links: Array, T: Array, W: Array) -> None:
    """T[f] (3x4, row-major, 12 values) = pose of frame f in the base frame at group configuration q
    (W: scratch, `sine_scratch(q.shape[0])`), the sphere checker's forward kinematics.

    The sines and cosines come from `sines`, not from the C library: they differ from math.sin and math.cos
    by at most 2.2e-16 (2 units in the last place; the test allows 1e-15). A pair (s, 1 - c) off by e in
    each turns a joint's transform by an angle of ~e and scales it by 1 + O(e), which moves a point by at
    most e times its distance from the joint's axis: summed over the joints above a frame, for an arm of
    ~1 m and 7 joints, below 1e-14 m. The sphere checker's margins (`spheres._ROUNDING`, 1e-9 m a sphere)
    cover that many times over, so its CLEAR and COLLIDES stay sound. Measured on Panda states: 264 -> 97
    ns a state (C library sines, the old transform -> `sines` and `chain_poses`)."""
    sines(q, W)
    chain_poses(q, joint_terms, joint_links, T, W)


__all__ = [
    "CACHE",
    "COMPILED_SOURCES",
    "SINCOS_BOUND",
    "borrowed",
    "chain_frames",
    "chain_poses",
    "compiled_cache",
    "from_ordered_key",
    "kernel",
    "leaf",
    "libm_sines",
    "ordered_key",
    "random_state",
    "seed_stream",
    "sine_scratch",
    "sines",
    "uniform",
]
