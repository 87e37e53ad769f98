"""Fixtures for the processing-stage tests: small synthetic track tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest


def make_track(n=600, *, drifter="D1", dt_s=1.0, u=0.3, v=-0.1, noise_m=0.0, seed=0, drop=(),
               t0="2024-03-01T00:00:00Z"):
    """A track at constant velocity (u, v) m/s, optional white noise, ``drop``: slot indices removed."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    keep = np.ones(n, bool)
    keep[list(drop)] = False
    k = k[keep]
    t = pd.Timestamp(t0) + pd.to_timedelta(k * dt_s, unit="s")
    e = 380000.0 + u * k * dt_s + noise_m * rng.standard_normal(k.size)
    nn = 6465000.0 + v * k * dt_s + noise_m * rng.standard_normal(k.size)
    return pd.DataFrame(
        {
            "drifter": drifter,
            "time": t,
            "easting": e,
            "northing": nn,
            "rejected": np.zeros(k.size, bool),
            "flag": np.zeros(k.size, np.uint32),
            "source": f"{drifter}.nmea",
        }
    )


@pytest.fixture
def track():
    return make_track
