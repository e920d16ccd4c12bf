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


@intrinsic
def _float_bits(typingctx: Any, x: Any) -> Any:
    if x != types.float64:
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], context.get_value_type(types.int64))

    return types.int64(types.float64), codegen


@intrinsic
def _bits_float(typingctx: Any, b: Any) -> Any:
    if b != types.int64:
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        return builder.bitcast(args[0], context.get_value_type(types.float64))

    return types.float64(types.int64), codegen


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
    the state and the generator's stream afterwards are the same, in 1 us instead of 14 (twice a plan)."""
    if isinstance(rng.bit_generator, _RAW_UINT64):
        state = np.asarray(rng.bit_generator.random_raw(4), dtype=np.uint64)
    else:
        state = rng.integers(0, _UINT64_MAX, size=4, dtype=np.uint64, endpoint=True)
    if not state.any():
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


@leaf
def uniform(state: Array) -> float:
    """A uniform draw in [0, 1) from the stream in `state` (the top 53 bits)."""
    return float(_next(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# --- the poses of a chain's frames -----------------------------------------------------------------------
@kernel
def chain_frames(q: Array, joint_terms: Array, joint_links: Array, T: Array, A: Array) -> None:
    """T[f] (3x4, row-major, 12 values) = pose of frame f in the base frame at group configuration q
    (A: scratch of 12)."""
    T[0, :] = 0.0
    T[0, 0] = T[0, 5] = T[0, 10] = 1.0
    for k in range(joint_terms.shape[0]):
        x = q[joint_links[k, 1]]
        if joint_links[k, 2]:
            for e in range(12):
                A[e] = joint_terms[k, 0, e] + x * joint_terms[k, 3, e]
        else:
            s = math.sin(x)
            c1 = 1.0 - math.cos(x)
            for e in range(12):
                A[e] = joint_terms[k, 0, e] + s * joint_terms[k, 1, e] + c1 * joint_terms[k, 2, e]
        p = joint_links[k, 0]
        o = k + 1
        for r in range(3):
            p0, p1, p2 = T[p, 4 * r], T[p, 4 * r + 1], T[p, 4 * r + 2]
            for c in range(4):
                T[o, 4 * r + c] = p0 * A[c] + p1 * A[4 + c] + p2 * A[8 + c]
            T[o, 4 * r + 3] += T[p, 4 * r + 3]


__all__ = [
    "CACHE",
    "COMPILED_SOURCES",
    "borrowed",
    "chain_frames",
    "compiled_cache",
    "from_ordered_key",
    "kernel",
    "leaf",
    "ordered_key",
    "random_state",
    "uniform",
]
