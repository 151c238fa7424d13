"""Synthetic FRFs of a free-free beam-like structure with known modes (shared by the EMA tests)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fullfield.analysis.modal import model_frf

#: beta_n L of the free-free Euler-Bernoulli beam's first six bending modes.
BETA_L = np.array([4.730041, 7.853205, 10.995608, 14.137165, 17.278760, 20.420352])


@dataclass(frozen=True)
class Truth:
    freq: np.ndarray          # (n_freq,) Hz
    lambdas: np.ndarray       # (n_modes,) all bending modes (5 in band + 1 above), rad/s
    fn: np.ndarray            # (n_modes,) Hz
    zeta: np.ndarray          # (n_modes,)
    phi_acc: np.ndarray       # (n_modes, n_acc) mass-normalised
    phi_cam: np.ndarray       # (n_modes, n_cam) mass-normalised
    drive_cam: int            # camera location of the hammer
    acc: np.ndarray           # (n_acc, n_freq) accelerance, noisy
    cam: np.ndarray           # (n_cam, n_freq) receptance, noisy
    acc_clean: np.ndarray
    cam_clean: np.ndarray


def beam_shapes(x: np.ndarray, length: float, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Mass-normalised bending (6, n) and rigid-body (2, n) shapes of a uniform free-free beam."""
    b = BETA_L[:, None] / length
    s = (np.cosh(BETA_L) - np.cos(BETA_L)) / (np.sinh(BETA_L) - np.sin(BETA_L))
    xx = x[None, :]
    phi = np.cosh(b * xx) + np.cos(b * xx) - s[:, None] * (np.sinh(b * xx) + np.sin(b * xx))
    # Each shape has mean square 1 over the beam, so phi / sqrt(mass) is mass-normalised.
    phi = phi / np.sqrt(mass)
    rigid = np.vstack([np.ones_like(x) / np.sqrt(mass),
                       (x - length / 2) * np.sqrt(12.0 / mass) / length])
    return phi, rigid


def synth(rng: np.random.Generator, *, n_cam: int = 200, f1: float = 120.0,
          zeta=(0.0015, 0.003, 0.005, 0.008, 0.01, 0.01), acc_noise: float = 0.01,
          cam_noise: float = 0.03, df: float = 1.0, f_max: float = 2000.0) -> Truth:
    """FRFs of a 0.5 m, 2.9 kg beam hit at 0.1 m; accelerometers at 0.1, 0.3, 0.45 m.

    Noise: complex Gaussian. Accelerometers: std = ``acc_noise`` times each FRF's RMS over the
    band. Camera: one level for all points (a camera's noise floor is the same everywhere),
    std = ``cam_noise`` times the RMS over all points and lines of the elastic part (without the
    rigid-body term, which dominates the receptance near 0 Hz).
    """
    length, mass = 0.5, 2.9
    freq = np.arange(0.0, f_max + df / 2, df)
    fn = f1 * (BETA_L / BETA_L[0]) ** 2
    zeta = np.asarray(zeta, dtype=float)
    wn = 2 * np.pi * fn
    lam = -zeta * wn + 1j * wn * np.sqrt(1 - zeta ** 2)
    x_acc = np.array([0.1, 0.3, 0.45])
    x_cam = np.linspace(0.0, length, n_cam)
    drive_cam = int(np.argmin(np.abs(x_cam - 0.1)))
    x_cam[drive_cam] = 0.1
    phi_a, rig_a = beam_shapes(x_acc, length, mass)
    phi_c, rig_c = beam_shapes(x_cam, length, mass)
    phi_k, rig_k = beam_shapes(np.array([0.1]), length, mass)

    def frfs(phi, rig, kind, rigid=True):
        a = phi * phi_k / (2j * lam.imag[:, None])
        low = (rig * rig_k).sum(axis=0) * rigid  # rigid-body receptance -low / w^2 exactly
        f = freq.copy()
        f[0] = df  # placeholder: the 0 Hz line is replaced below
        h = model_frf(f, lam, a, lower=low, kind=kind)
        h[:, 0] = 0.0 if kind == "receptance" else h[:, 0]
        return h

    acc = frfs(phi_a, rig_a, "accelerance")
    cam = frfs(phi_c, rig_c, "receptance")

    def noisy(h, std):
        n = rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)
        return h + std * n / np.sqrt(2)

    acc_std = acc_noise * np.sqrt(np.mean(np.abs(acc[:, 1:]) ** 2, axis=1, keepdims=True))
    elastic = frfs(phi_c, rig_c, "receptance", rigid=False)
    cam_std = cam_noise * np.sqrt(np.mean(np.abs(elastic[:, 1:]) ** 2))
    return Truth(freq, lam, fn, zeta, phi_a, phi_c, drive_cam, noisy(acc, acc_std), noisy(cam, cam_std),
                 acc, cam)
