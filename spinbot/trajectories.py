"""Desired joint trajectories for excitation: sums of sinusoids, chirps, smooth random.

Every family is a closed-form function of time with analytic velocity, bounded inside the
box ``[lo, hi]`` per joint by construction, and seeded through a ``numpy.random.Generator``.
Shapes are batch first: ``(batch, steps, 3)``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from robokit import signals
from robokit.errors import InputError

FAMILIES = ("sinusoids", "chirp", "random")


@dataclass(frozen=True)
class Excitation:
    """Parameters of one family for a batch of trajectories (arrays are (batch, 3, K)).

    The signal per joint is ``center + half * s(t)`` with ``|s(t)| <= 1`` for all t.
    """

    family: str
    center: np.ndarray  # (3,)
    half: np.ndarray  # (3,)
    amp: np.ndarray  # (B, 3, K)
    freq: np.ndarray  # (B, 3, K) [Hz]; for the chirp: (B, 3, 2) start/end
    phase: np.ndarray  # (B, 3, K) [rad]
    duration: float  # [s], the chirp's sweep time

    @property
    def batch(self) -> int:
        return self.amp.shape[0]

    def evaluate(self, t: np.ndarray, period: float | None = None,
                 out: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Desired (q, qd), each (batch, len(t), 3), at times t [s].

        With ``period`` [s] and t consecutive samples k * period (a log's samples), the
        constant-frequency families are summed by :func:`_rotations` (compiled; each sinusoid
        advanced by a rotation per sample from its exact phase at every :data:`ANCHOR`-th
        sample: float64, within 1e-11 of the float64 closed form over 1000 s, and the same
        numbers for any split of the samples into pieces). Otherwise (the chirp, other times,
        or without numba) phases are reduced to one cycle in float64 and the sines taken in
        float32 (SIMD, ~30x faster than float64 sines); a desired trajectory needs no more than
        ~1e-7. ``out``: two float64 (batch, len(t), 3) arrays to write (q, qd) into.
        """
        t = np.asarray(t, dtype=float)
        first = _first_sample(t, period) if self.family != "chirp" else None
        fn = _rotations_kernel() if first is not None else None
        if fn is None:
            q, qd = self._numpy(t)
            if out is None:
                return q, qd
            out[0][...], out[1][...] = q, qd
            return out
        shape = (self.batch, t.size, 3)
        if out is None:
            s, sd = np.zeros(shape), np.zeros(shape)
        else:
            s, sd = out
            s[...] = 0.0
            sd[...] = 0.0
        fn(first, t.size, float(period), self.amp, self.freq, self.phase, s, sd, ANCHOR)
        return self._scaled(s, sd)

    def _scaled(self, s: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """center + half s, half sd (in place), after the random family's tanh limit."""
        if self.family == "random":  # soft-limit a random signal
            th = np.tanh(s)
            sd *= 1.0 - th**2
            s[...] = th
        s *= self.half
        s += self.center
        sd *= self.half
        return s, sd

    def _numpy(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = t[None, :, None]  # (1, n, 1)
        shape = (self.batch, t.shape[1], 3)
        s = np.zeros(shape, np.float32)
        sd = np.zeros(shape, np.float32)
        cycles, whole = np.empty(shape), np.empty(shape)  # reused: no fresh pages per term
        ang, trig = np.empty(shape, np.float32), np.empty(shape, np.float32)
        two_pi = np.float32(2 * np.pi)
        for k in range(self.amp.shape[-1]):  # a few components: loop, arrays stay (B, n, 3)
            amp = self.amp[:, None, :, k].astype(np.float32)
            cyc0 = self.phase[:, None, :, k] / (2 * np.pi)
            if self.family == "chirp":
                f0, f1 = self.freq[:, None, :, 0], self.freq[:, None, :, 1]
                rate_k = (f1 - f0) / self.duration
                np.multiply((f0 + 0.5 * rate_k * t), t, out=cycles)
                rate = (two_pi * (f0 + rate_k * t)).astype(np.float32)
            else:
                f = self.freq[:, None, :, k]
                np.multiply(f, t, out=cycles)
                rate = (two_pi * f).astype(np.float32)
            cycles += cyc0
            cycles -= np.floor(cycles, out=whole)
            ang[...] = cycles
            ang *= two_pi
            s += np.multiply(amp, np.sin(ang, out=trig), out=trig)
            sd += np.multiply(amp * rate, np.cos(ang, out=trig), out=trig)
        return self._scaled(s.astype(float), sd.astype(float))


ANCHOR = 256
"""Samples between two exact phases in :func:`_rotations`."""


def _first_sample(t: np.ndarray, period: float | None) -> int | None:
    """k0 if ``t`` is exactly the samples (k0 + i) * period, i = 0, 1, ..., else None."""
    if period is None or not (np.isfinite(period) and period > 0) or t.ndim != 1 or not t.size:
        return None
    if not np.all(np.isfinite(t)) or t[0] < 0 or t[-1] / period > 2**52:
        return None
    k0 = int(round(t[0] / period))
    k = np.arange(k0, k0 + t.size, dtype=float)
    return k0 if np.array_equal(k * period, t) else None


def _rotations(k0, n, period, amp, freq, phase, s, sd, anchor):  # pragma: no cover - numba
    """s += sum_k a sin(2 pi (f t + phase / 2 pi)), sd += its derivative, at the samples
    t = (k0 + i) period, i < n: each sinusoid's (cos, sin) set to its exact value (the phase
    reduced to one cycle in float64) at every sample index that is a multiple of ``anchor``
    and advanced by a rotation of 2 pi f period per sample in between."""
    two_pi = 2.0 * np.pi
    start = (k0 // anchor) * anchor
    for b in range(amp.shape[0]):
        for j in range(amp.shape[1]):
            for k in range(amp.shape[2]):
                a, f, cyc0 = amp[b, j, k], freq[b, j, k], phase[b, j, k] / two_pi
                aw = a * two_pi * f
                cr, sr = np.cos(two_pi * f * period), np.sin(two_pi * f * period)
                c = sn = 0.0
                for i in range(start, k0 + n):
                    if i % anchor == 0:
                        cyc = f * (i * period) + cyc0
                        cyc -= np.floor(cyc)
                        c, sn = np.cos(two_pi * cyc), np.sin(two_pi * cyc)
                    if i >= k0:
                        s[b, i - k0, j] += a * sn
                        sd[b, i - k0, j] += aw * c
                    c, sn = c * cr - sn * sr, sn * cr + c * sr


@functools.cache
def _rotations_kernel():
    """:func:`_rotations` compiled (numba, nogil: the simulation threads evaluate in
    parallel), or None without numba."""
    try:
        import numba
    except ImportError:
        return None
    # compiled on its first call: from the main thread, signals wait for it (held_calls)
    return signals.held_calls(numba.njit(nogil=True, cache=False)(_rotations))


def make_excitation(
    family: str,
    batch: int,
    duration: float,
    limits: np.ndarray,
    rng: np.random.Generator,
    *,
    fmax: float = 2.0,
) -> Excitation:
    """Draw the random parameters of ``batch`` trajectories of one family.

    Args:
      family: one of FAMILIES.
      batch: number of trajectories.
      duration: trajectory length [s] (sets the chirp's sweep).
      limits: (3, 2) box the desired positions stay in [m, rad, m].
      rng: the random generator.
      fmax: highest excitation frequency [Hz]; the lowest are fixed fractions of it
        (sinusoids 0.2, chirp start 0.1-0.3, random 0.05).
    """
    if not (np.isfinite(fmax) and fmax > 0):
        raise InputError(f"fmax must be a positive frequency [Hz], got {fmax}")
    if family not in FAMILIES:
        raise InputError(f"unknown trajectory {family!r}; choose one of {', '.join(FAMILIES)}")
    limits = np.asarray(limits, dtype=float)
    center = limits.mean(axis=1)
    half = 0.5 * (limits[:, 1] - limits[:, 0])
    if family == "sinusoids":
        k = 3
        amp = rng.uniform(0.3, 1.0, (batch, 3, k))
        amp /= amp.sum(axis=-1, keepdims=True)  # sum |a| = 1 bounds |s| by 1
        freq = rng.uniform(0.2 * fmax, fmax, (batch, 3, k))
        phase = rng.uniform(0, 2 * np.pi, (batch, 3, k))
    elif family == "chirp":
        amp = np.ones((batch, 3, 1))
        freq = np.stack(
            [rng.uniform(0.1, 0.3, (batch, 3)) * fmax, rng.uniform(0.6, 1.0, (batch, 3)) * fmax],
            axis=-1,
        )
        phase = rng.uniform(0, 2 * np.pi, (batch, 3, 1))
    else:  # random: band-limited Gaussian-like noise, RMS 0.7, soft-limited by tanh
        k = 8
        freq = rng.uniform(0.05 * fmax, fmax, (batch, 3, k))
        amp = rng.normal(size=(batch, 3, k)) / np.sqrt(1.0 + freq)  # pinkish spectrum
        amp *= 0.7 / np.sqrt(0.5 * np.sum(amp**2, axis=-1, keepdims=True))  # RMS 0.7
        phase = rng.uniform(0, 2 * np.pi, (batch, 3, k))
    return Excitation(family, center, half, amp, freq, phase, max(float(duration), 1e-9))
