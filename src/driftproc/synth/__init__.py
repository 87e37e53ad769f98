"""Synthetic surfzone drifter data: physics, NMEA logs and the truth.

Pure, seeded and vectorised.  The pieces, each documented with its units and
formulas:

* :mod:`~driftproc.synth.frame` shore-aligned frame <-> UTM (EPSG:32750) <-> lat/lon;
* :mod:`~driftproc.synth.beach` planar beach, bore celerity sqrt(g (h + H));
* :mod:`~driftproc.synth.currents` divergence-free longshore current + rip cells;
* :mod:`~driftproc.synth.waves` sea-swell and infragravity orbital motion;
* :mod:`~driftproc.synth.gps_error` coloured GPS error (Gauss-Markov + white);
* :mod:`~driftproc.synth.nmea` vectorised GGA/RMC/GSA/GSV rendering, 0.0001' rounding;
* :mod:`~driftproc.synth.deployment` a deployment of several drifters and its truth;
* :mod:`~driftproc.synth.stationary` a stationary-receiver test;
* :mod:`~driftproc.synth.benchmark` large files for benchmarks;
* :mod:`~driftproc.synth.sample` the committed ``sample_data/``.

See ``docs/sample_data.md``.
"""

from driftproc.synth.beach import PlanarBeach, bore_speed_m_s
from driftproc.synth.benchmark import write_benchmark_nmea, write_deployment_tree
from driftproc.synth.currents import RipCurrentField
from driftproc.synth.deployment import (
    Deployment,
    DeploymentConfig,
    DropoutModel,
    SurfingModel,
    simulate_deployment,
    write_nmea,
    write_truth,
)
from driftproc.synth.frame import CITY_BEACH, ShoreFrame
from driftproc.synth.gps_error import GpsErrorModel, gauss_markov, gps_error
from driftproc.synth.logger import LoggerModel
from driftproc.synth.nmea import nmea_checksum, render_epochs
from driftproc.synth.sample import SAMPLE_SEED, make_sample_data
from driftproc.synth.stationary import StationaryConfig, StationaryTest, simulate_stationary, write_stationary
from driftproc.synth.waves import WaveField

__all__ = [
    "CITY_BEACH",
    "Deployment",
    "DeploymentConfig",
    "DropoutModel",
    "GpsErrorModel",
    "LoggerModel",
    "PlanarBeach",
    "RipCurrentField",
    "SAMPLE_SEED",
    "ShoreFrame",
    "StationaryConfig",
    "StationaryTest",
    "SurfingModel",
    "WaveField",
    "bore_speed_m_s",
    "gauss_markov",
    "gps_error",
    "make_sample_data",
    "nmea_checksum",
    "render_epochs",
    "simulate_deployment",
    "simulate_stationary",
    "write_nmea",
    "write_stationary",
    "write_benchmark_nmea",
    "write_deployment_tree",
    "write_truth",
]
