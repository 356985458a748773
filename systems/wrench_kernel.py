"""The capsule's gravity wrench on the detector's bodies as one compiled call (numba): the contraction of
:class:`~eptest_drake.capsule.field.WrenchEvaluator` written as loops, for the fall Diagram's float force path.

Inputs are the evaluator's own tables (:meth:`~eptest_drake.capsule.field.WrenchEvaluator.moment_tensors`, built
from its integrals at R = I, and :meth:`~eptest_drake.capsule.field.WrenchEvaluator.centre_tables`, its weights
H about one expansion centre), so the numbers are the same contraction; the result is written into ``out``
(B, 6):

- **Rotated integrals.**  Each body's integrals of order k ≤ n are the entries of its symmetric moment tensor
  T_k = ∫ x^⊗k dm (3^k entries, flat, row-major); in K they are T'_k = R_KB^⊗k T_k, formed as k mode products
  (T' = R applied along each index in turn, 3 multiply-adds per entry per index), and J_K[α] is the entry of
  T'_|α| at one index tuple with the counts α.  (The evaluator forms the same rotation through its moment
  points; the two agree to rounding.)
- **Shift and contraction.**  d = p_KB − c from the shared centre c; the shift degree K: the degree-k terms in
  d are of relative size ≲ (3 |d|_∞ / r)^k with r the distance from the centre to the nearest lump (the radius
  of convergence of the field's Taylor series there), so the terms above K, with (3 |d|_∞ / r)^(K+1) below the
  kept tail (1e-20), are dropped (the detector's bodies stay within ~1e-6 m of the release point: K = 3); the
  monomials d^δ of the first rows of the centre's weights, and ``(F, τ)_a = Σ_α J_K[α] Σ_δ H[α, δ, a] d^δ``.

Shapes: ``R_KB`` (B, 3, 3), ``p_KB`` (B, 3) [m]; the result (B, 6): F_Bo_K [N] and τ_Bo_K [N m].

Source: as :class:`~eptest_drake.capsule.field.WrenchEvaluator` (textbook tensor algebra: a rotated body's
moments are its rotated moment tensor; the exact Taylor shift of the field's weights).
The compiled code is cached on disk where numba can keep a cache (:func:`compile_kernel`): beside the module
(``systems/__pycache__``), else numba's user-wide cache (``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``), else
a private directory of this user's own in the temporary directory (``$TMPDIR/eptest-drake-numba-<uid>``, mode
0700), else not at all: a read-only install or a user with no writable home compiles the kernels in memory and
never fails to import.

Tested in: tests/test_detector_forces.py::test_compiled_forces_match_the_generic_path
Tested in: tests/test_packaging.py::test_an_unprivileged_user_runs_a_read_only_install
"""

from __future__ import annotations

import math

import numba
import numba.core.config
import numpy as np

from eptest_drake.atomic import private_temp_dir

__all__ = ["AVAILABLE", "numba", "tensor_contraction", "compile_kernel", "KERNEL_CACHE"]

#: where each compiled kernel keeps its cache: function name → "numba's own" (beside the module or the user-wide
#: cache), a private temporary directory, or "none"
KERNEL_CACHE: dict = {}


def compile_kernel(fn, **options):
    """``numba.njit(cache=True, **options)(fn)`` with a cache where one can be kept (see the module docstring),
    else ``numba.njit(cache=False, ...)``: never numba's "cannot cache function …: no locator available" at
    import.  The choice is recorded in :data:`KERNEL_CACHE`."""
    try:
        out = numba.njit(cache=True, **options)(fn)
        KERNEL_CACHE[fn.__name__] = "numba's own"
        return out
    except RuntimeError as e:
        if "locator" not in str(e):
            raise
    d = private_temp_dir("numba")
    if d is not None:
        old = numba.core.config.CACHE_DIR
        numba.core.config.CACHE_DIR = d       # read when the dispatcher picks its cache locator, here
        try:
            out = numba.njit(cache=True, **options)(fn)
            KERNEL_CACHE[fn.__name__] = d
            return out
        except RuntimeError:
            pass
        finally:
            numba.core.config.CACHE_DIR = old
    KERNEL_CACHE[fn.__name__] = "none"
    return numba.njit(cache=False, **options)(fn)

#: whether the compiled kernels are in use (numba is a dependency; the Python path is the reference they are
#: tested against and the fallback where they do not apply)
AVAILABLE = True


def _tensor_contraction(R_KB, p_KB, centre, T0, tensor_start, order_of_moment, rep_of_moment, Hr, exps, rows_upto,
                        r, log_tail, out):
    B = R_KB.shape[0]
    nm = order_of_moment.shape[0]
    n = 0
    for m in range(nm):
        n = max(n, order_of_moment[m])
    N = rows_upto.shape[0]
    # the shift degree: the largest |d|_∞ over the bodies against the centre's radius of convergence
    dm = 0.0
    for b in range(B):
        for i in range(3):
            dm = max(dm, abs(p_KB[b, i] - centre[i]))
    ratio = 3.0 * dm / r
    if ratio <= 0.0:
        K = 0
    elif ratio >= 1.0:
        K = N - 1
    else:
        K = int(min(N - 1, max(0, math.ceil(log_tail / math.log(ratio)) - 1)))
    nr = rows_upto[K]
    size = tensor_start[n + 1]
    T = np.empty(size)
    U = np.empty(size)
    JK = np.empty(nm)
    md = np.empty(nr)
    px = np.empty(K + 1)
    py = np.empty(K + 1)
    pz = np.empty(K + 1)
    for b in range(B):
        # the moment tensors of every order rotated into K: k mode products for order k
        for j in range(size):
            T[j] = T0[b, j]
        for k in range(1, n + 1):
            s0 = tensor_start[k]
            L = 3 ** k
            for t in range(k):
                stride = 3 ** (k - 1 - t)                 # index t of the flat entry: (prefix, digit, suffix)
                for pre in range(3 ** t):
                    base = s0 + pre * 3 * stride
                    for dgt in range(3):
                        r0, r1, r2 = R_KB[b, dgt, 0], R_KB[b, dgt, 1], R_KB[b, dgt, 2]
                        at = base + dgt * stride
                        for suf in range(stride):
                            i0 = base + suf
                            U[at + suf] = r0 * T[i0] + r1 * T[i0 + stride] + r2 * T[i0 + 2 * stride]
                for idx in range(L):
                    T[s0 + idx] = U[s0 + idx]
        for m in range(nm):
            JK[m] = T[tensor_start[order_of_moment[m]] + rep_of_moment[m]]
        # the shift monomials d^δ of the first nr rows
        d0, d1, d2 = p_KB[b, 0] - centre[0], p_KB[b, 1] - centre[1], p_KB[b, 2] - centre[2]
        px[0] = py[0] = pz[0] = 1.0
        for i in range(1, K + 1):
            px[i] = px[i - 1] * d0
            py[i] = py[i - 1] * d1
            pz[i] = pz[i - 1] * d2
        for j in range(nr):
            md[j] = px[exps[j, 0]] * py[exps[j, 1]] * pz[exps[j, 2]]
        o0 = o1 = o2 = o3 = o4 = o5 = 0.0
        for m in range(nm):
            Jm = JK[m]
            for j in range(nr):
                w = Jm * md[j]
                h = 6 * j
                o0 += w * Hr[m, h]
                o1 += w * Hr[m, h + 1]
                o2 += w * Hr[m, h + 2]
                o3 += w * Hr[m, h + 3]
                o4 += w * Hr[m, h + 4]
                o5 += w * Hr[m, h + 5]
        out[b, 0], out[b, 1], out[b, 2], out[b, 3], out[b, 4], out[b, 5] = o0, o1, o2, o3, o4, o5
    return out


tensor_contraction = compile_kernel(_tensor_contraction, nogil=True)
