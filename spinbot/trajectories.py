"""Desired joint trajectories for excitation: sums of sinusoids, chirps, smooth random.

Every family is a closed-form function of time with analytic velocity, bounded inside the
box ``[lo, hi]`` per joint by construction, and seeded through a ``numpy.random.Generator``.
Shapes are batch first: ``(batch, steps, 3)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired (q, qd), each (batch, len(t), 3), at times t [s].

        Phases are reduced to one cycle in float64 and the sines taken in float32 (SIMD,
        ~30x faster than float64 sines); a desired trajectory needs no more than ~1e-7.
        """
        t = np.asarray(t, dtype=float)[None, :, None]  # (1, n, 1)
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
        s, sd = s.astype(float), sd.astype(float)
        if self.family == "random":  # soft-limit a random signal
            th = np.tanh(s)
            s, sd = th, (1.0 - th**2) * sd
        return self.center + self.half * s, self.half * sd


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
