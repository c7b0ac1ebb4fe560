"""Measurement model of joint sensors: encoder quantisation and Gaussian noise (seeded)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlcc.records import value_type


@dataclass(frozen=True)
@value_type
class Sensors:
    """Measurement model of q and qd: encoder quantisation (rad) and Gaussian noise (std)."""

    encoder_resolution: float = 0.0  # rad per count; 0 = ideal
    position_noise: float = 0.0  # rad (standard deviation)
    velocity_noise: float = 0.0  # rad/s (standard deviation)
    seed: int = 0

    @property
    def ideal(self) -> bool:
        return (self.encoder_resolution == 0 and self.position_noise == 0
                and self.velocity_noise == 0)

    def measure(self, rng: np.random.Generator, q: np.ndarray, qd: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """Measured (q, qd) from the true state."""
        if self.encoder_resolution > 0:
            q = np.round(q / self.encoder_resolution) * self.encoder_resolution
        if self.position_noise > 0:
            q = q + rng.normal(scale=self.position_noise, size=q.shape)
        if self.velocity_noise > 0:
            qd = qd + rng.normal(scale=self.velocity_noise, size=qd.shape)
        return q, qd

    def noise(self, samples: int, dof: int, rng: np.random.Generator | None = None
              ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The noise `measure` would add over `samples` calls: (samples, dof) arrays or None;
        from `rng`, by default a generator seeded with `seed` (numpy.random is imported only
        where there is noise to draw).

        Drawn in measure's order (per sample: position, then velocity) as loc + scale * z, the
        way Generator.normal computes it, so both give the same numbers to the last bit.
        """
        scales = [s for s in (self.position_noise, self.velocity_noise) if s > 0]
        if not scales:
            return None, None
        rng = np.random.default_rng(self.seed) if rng is None else rng
        z = rng.standard_normal(size=(samples, len(scales), dof))
        drawn = iter(0.0 + scale * z[:, k] for k, scale in enumerate(scales))
        return (next(drawn) if self.position_noise > 0 else None,
                next(drawn) if self.velocity_noise > 0 else None)
