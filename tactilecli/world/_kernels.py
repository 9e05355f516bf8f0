"""numba kernels of the world's audio engine; importing this module needs numba.

:func:`resonate` runs every one-pole complex resonator over every active run, as
``AudioEngine._modal``'s numpy path does with one ``scipy.signal.lfilter`` call per mode and
run. The recursion is written out with the operations lfilter's complex direct form II
transposed performs for ``b = [1]``, ``a = [1, -p]`` (in the same order, no fused multiply-add,
no fast-math), so both paths give the same float32 samples bit for bit.

:func:`gather` is ``AudioEngine._gather``'s block copy with its cross-fades (float32 arithmetic
as numpy does it); the random block offsets are drawn by the caller.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

jit = njit(nogil=True, cache=True, boundscheck=False)


@jit
def resonate(x: Any, y: Any, poles: Any, zi: Any, state_nz: Any, carry: bool, ring: Any, starts: Any,
             ends: Any, last_run: bool, new_state: Any) -> None:
    """x, y: float32 [m, n] (excitation, output); poles, zi: complex128 [m] (zi: p * state,
    the initial delay of the first run where ``carry``); state_nz: bool [m]; ring: int64 [m];
    starts, ends: int64 [runs]; new_state: complex128 [m], set for modes ringing at the end.

    Each mode runs from a run's start to its ``stop`` (as in the numpy path); the modes of a run
    advance together, sample by sample, so their independent recursions overlap in the CPU
    (one mode alone waits on its own multiply-add chain). ``act`` holds the modes still running,
    sorted by stop, longest first.
    """
    m, n = x.shape
    stop = np.empty(m, np.int64)
    act = np.empty(m, np.int64)
    zr = np.zeros(m)  # delay (real, imaginary) per mode
    zm = np.zeros(m)
    yr = np.zeros(m)  # the latest output per mode
    yi = np.zeros(m)
    ar = np.empty(m)  # a[1] = -pole
    ai = np.empty(m)
    for k in range(m):
        ar[k] = -poles[k].real
        ai[k] = -poles[k].imag
    for r in range(starts.size):
        s = starts[r]
        e = ends[r]
        c = carry and r == 0
        na = 0
        for k in range(m):
            last = -1
            for i in range(e - 1, s - 1, -1):
                if x[k, i] != 0:
                    last = i - s
                    break
            if last < 0 and not (c and state_nz[k]):
                continue
            stop[k] = min(e, s + ring[k] + (last if last >= 0 else 0))
            if c:
                zr[k] = zi[k].real
                zm[k] = zi[k].imag
            else:
                zr[k] = 0.0
                zm[k] = 0.0
            j = na
            while j > 0 and stop[act[j - 1]] < stop[k]:
                act[j] = act[j - 1]
                j -= 1
            act[j] = k
            na += 1
        i = s
        while na > 0:
            while na > 0 and stop[act[na - 1]] <= i:
                k = act[na - 1]
                if e == n and last_run and stop[k] == e:
                    new_state[k] = complex(yr[k], yi[k])
                na -= 1
            if na == 0:
                break
            for j in range(na):
                k = act[j]
                xr = np.float64(x[k, i])
                a = zr[k] + (xr - 0.0)
                b = zm[k] + (0.0 * xr + 0.0)
                zr[k] = (0.0 * xr - 0.0) - (ar[k] * a - ai[k] * b)
                zm[k] = (0.0 * xr + 0.0) - (ai[k] * a + ar[k] * b)
                yr[k] = a
                yi[k] = b
                y[k, i] = np.float32(a)
            i += 1


@jit
def gather(out: Any, table: Any, offs: Any, block: int, fade: int, fade_out: Any, fade_in: Any) -> None:
    """out: float32 [n + fade] with out[:fade] zero; blocks of ``block`` samples from ``table``
    at ``offs``, each cross-faded over ``fade`` samples into the one before."""
    size = out.size
    for b in range(offs.size):
        a = b * block
        o = offs[b]
        end = min(a + block + fade, size)
        for j in range(end - a):
            if j < fade:
                out[a + j] = out[a + j] * fade_out[j] + table[o + j] * fade_in[j]
            else:
                out[a + j] = table[o + j]


@jit
def scatter_add(x: Any, pos: Any, vals: Any) -> None:
    """``np.add.at(x.T, pos, vals.T)`` for float32 x [m, n], int64 pos [k], float64 vals [m, k]:
    each sum in float64, rounded to float32, in index order."""
    m = x.shape[0]
    for i in range(pos.size):
        p = pos[i]
        for j in range(m):
            x[j, p] = np.float32(np.float64(x[j, p]) + vals[j, i])
