"""Figures of the stationary-test analysis (paper Figs. 8 and 9).

Both functions take the report of :func:`driftproc.analysis.noise.analyse_stationary`
and write a PNG.  matplotlib is imported inside the functions with the ``Agg``
backend, so importing this module costs nothing and needs no display.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from driftproc.plots._mpl import pyplot, write_figure

__all__ = ["plot_scatter", "plot_spectra", "plot_doppler"]


def _pos(x):
    """Values for a log axis: non-positive values (a static receiver's zero power) become NaN."""
    x = np.asarray(x, dtype=float)
    return np.where(x > 0, x, np.nan)


def _save(fig, path, dpi):
    return write_figure(fig, path, close=False, dpi=dpi)


def plot_scatter(report: dict, path: str | os.PathLike, *, dpi: int = 100, max_points: int = 20000) -> Path:
    """Fig. 8: fixes of the stationary receiver(s) about their mean, with the 95 % circles.

    Circles of radius ``r95_easting_m`` and ``r95_northing_m`` (the paper's
    "95 % of fixes fall within circles of radii 2.2 and 3.6 m"), the 2-D 95 %
    circle ``r95_m`` and CEP50 are drawn about the mean position.

    Parameters
    ----------
    report : dict
        Output of ``analyse_stationary`` (needs ``"_scatter"``).
    path : path
        PNG to write.
    max_points : int
        At most this many fixes are drawn (evenly subsampled).
    """
    plt = pyplot()
    sc = report["_scatter"]
    e, n, rid = np.asarray(sc["easting_m"]), np.asarray(sc["northing_m"]), np.asarray(sc["receiver"])
    step = max(1, int(np.ceil(e.size / max_points)))
    fig, ax = plt.subplots(figsize=(5.6, 5.2))
    for r in dict.fromkeys(rid.tolist()):
        m = rid == r
        ax.plot(e[m][::step], n[m][::step], ".", ms=2, alpha=0.5, label=str(r) if len(set(rid)) > 1 else None)
    th = np.linspace(0, 2 * np.pi, 361)
    circles = [
        (report["r95_easting_m"], "C1", "-", f"95 % easting, r = {report['r95_easting_m']:.2f} m"),
        (report["r95_northing_m"], "C3", "-", f"95 % northing, r = {report['r95_northing_m']:.2f} m"),
        (report["r95_m"], "k", "--", f"95 % 2-D, r = {report['r95_m']:.2f} m"),
        (report["cep50_m"], "0.4", ":", f"CEP50, r = {report['cep50_m']:.2f} m"),
    ]
    for r, c, ls, lab in circles:
        ax.plot(r * np.cos(th), r * np.sin(th), color=c, ls=ls, lw=1.2, label=lab)
    lim = 1.15 * max(report["r95_m"], report["r95_easting_m"], report["r95_northing_m"],
                     np.quantile(np.hypot(e, n), 0.99) if e.size else 1.0)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("easting - mean (m)")
    ax.set_ylabel("northing - mean (m)")
    ax.set_title(
        f"Stationary test: {report['n_fixes']} fixes, {report['duration_s']:.0f} s\n"
        f"std E {report['std_easting_m']:.2f} m, N {report['std_northing_m']:.2f} m; "
        f"DRMS {report['drms_m']:.2f} m",
        fontsize=9,
    )
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="upper right")
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.1, top=0.9)
    try:
        return _save(fig, path, dpi)
    finally:
        plt.close(fig)


def plot_spectra(report: dict, path: str | os.PathLike, *, dpi: int = 100) -> Path:
    """Fig. 9: (a) position-error spectra with confidence bands, and the deployment's
    displacement spectra when given; (b) velocity and acceleration signal-to-noise
    lower bounds (eq. 45) with the threshold and the cutoff marked, or -- without a
    deployment -- the FDE coefficients (eqs. 40, 44) and the filter's power response.
    """
    from driftproc.analysis.error_budget import butterworth_zero_phase_power

    plt = pyplot()
    sp = report["spectra"]
    f = np.asarray(sp["frequency_hz"], dtype=float)
    fig, (a, b) = plt.subplots(2, 1, figsize=(6.4, 7.6), sharex=True)
    colors = {"easting": "C0", "northing": "C3"}
    for ax_name, c in colors.items():
        a.loglog(f, _pos(sp[f"error_psd_{ax_name}_m2_hz"]), color=c, lw=1.1,
                 label=f"stationary error, {ax_name}")
        a.fill_between(f, _pos(sp[f"error_ci_low_{ax_name}_m2_hz"]),
                       _pos(sp[f"error_ci_high_{ax_name}_m2_hz"]),
                       color=c, alpha=0.15, lw=0)
    dep = report.get("deployment")
    if dep:
        fd = np.asarray(dep["frequency_hz"], dtype=float)
        for ax_name, c in colors.items():
            a.loglog(fd, _pos(dep[f"signal_psd_{ax_name}_m2_hz"]), color=c, lw=1.6, ls="--",
                     label=f"deployment signal, {ax_name}")
    cutoff = report.get("cutoff_hz")
    conf = report["welch"]["confidence"]
    a.set_ylabel("PSD (m$^2$ Hz$^{-1}$)")
    a.set_title(
        f"(a) Welch, Hann {report['welch']['segment_s']:.0f} s segments, 50 % overlap, "
        f"{report['welch']['n_segments']} segments; bands {100 * conf:.0f} %",
        fontsize=8,
    )
    a.grid(True, which="both", lw=0.3)
    a.legend(fontsize=7)
    snr = report.get("snr")
    if snr:
        fs_ = np.asarray(snr["frequency_hz"], dtype=float)
        for ax_name, c in colors.items():
            b.loglog(fs_, _pos(snr[f"velocity_{ax_name}"]), color=c, lw=1.3, label=f"velocity, {ax_name}")
            b.loglog(fs_, _pos(snr[f"acceleration_{ax_name}"]), color=c, lw=1.0, ls=":",
                     label=f"acceleration, {ax_name}")
        b.axhline(report["threshold"], color="k", lw=0.8, ls="--", label=f"threshold {report['threshold']:g}")
        for ax_name, c in colors.items():
            fc = report.get(f"cutoff_{ax_name}_hz")
            if fc is not None and np.isfinite(fc):
                b.plot([fc], [report["threshold"]], "o", color=c, ms=5, mfc="none",
                       label=f"{ax_name} cutoff {fc:.3g} Hz")
        b.set_ylabel("signal-to-noise ratio, eq. 45 bound")
        b.set_title("(b) SNR of centred-difference velocity and acceleration", fontsize=8)
    else:
        fde = report["fde"]
        ff = np.asarray(fde["frequency_hz"], dtype=float)
        b.loglog(ff, fde["c_velocity"], color="C2", label="$C_u$ (eq. 40)")
        b.loglog(ff, fde["c_acceleration"], color="C4", label="$C_a$ (eq. 44)")
        flt = report["filter"]
        if flt.get("cutoff_hz"):
            h = butterworth_zero_phase_power(ff[ff < 0.5 / flt["sampling_interval_s"]],
                                             cutoff_hz=flt["cutoff_hz"],
                                             fs_hz=1.0 / flt["sampling_interval_s"], order=flt["order"])
            b.loglog(ff[ff < 0.5 / flt["sampling_interval_s"]], np.maximum(h, 1e-12), color="0.3", ls="-.",
                     label=f"filter power $|H|^4$, order {flt['order']}")
        b.set_ylim(1e-6, 2)
        b.set_ylabel("coefficient / power response")
        b.set_title("(b) no deployment given: FDE coefficients and filter response", fontsize=8)
    for ax in (a, b):
        if cutoff:
            ax.axvline(cutoff, color="k", lw=1.0, alpha=0.7)
    if cutoff:
        b.text(cutoff, b.get_ylim()[0], f" cutoff {cutoff:.3g} Hz\n ({report['cutoff_source']})",
               fontsize=7, va="bottom", ha="left")
    b.set_xlabel("frequency (Hz)")
    b.grid(True, which="both", lw=0.3)
    b.legend(fontsize=7)
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.07, top=0.96, hspace=0.12)
    try:
        return _save(fig, path, dpi)
    finally:
        plt.close(fig)


def plot_doppler(report: dict, path: str | os.PathLike, *, dpi: int = 100) -> Path:
    """Velocity-error spectra of a stationary receiver: its Doppler velocity, measured, next to the
    centred-difference velocity error predicted from its position error, with the crossover marked.

    Parameters
    ----------
    report : dict
        Output of ``analyse_stationary`` with a ``"doppler"`` section (the log has Doppler fields).
    path : path
        PNG to write (atomically).
    """
    plt = pyplot()
    dp = report["doppler"]
    sp = dp["spectra"]
    f = np.asarray(sp["frequency_hz"], dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for axis, c in (("east", "C0"), ("north", "C3")):
        ax.loglog(f, _pos(sp[f"doppler_psd_{axis}_m2_s2_hz"]), color=c, lw=1.3,
                  label=f"Doppler, measured, {axis}")
        ax.loglog(f, _pos(sp[f"positions_psd_{axis}_m2_s2_hz"]), color=c, lw=1.0, ls="--",
                  label=f"differenced positions, predicted, {axis}")
    lo = np.nanmin([np.nanmin(_pos(sp[f"doppler_psd_{a}_m2_s2_hz"])) for a in ("east", "north")])
    if np.isfinite(lo):
        ax.set_ylim(bottom=lo / 10)  # the differencing gain falls to zero at Nyquist
    fx = dp.get("crossover_hz")
    if fx:
        ax.axvline(fx, color="k", lw=0.9, alpha=0.7)
        ax.text(fx, ax.get_ylim()[0], f" crossover {fx:.3g} Hz", fontsize=7, va="bottom")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("velocity error PSD (m$^2$ s$^{-2}$ Hz$^{-1}$)")
    ax.set_title(f"Stationary receiver: Doppler velocity error, rms speed {dp['rms_speed_m_s']:.3f} m/s",
                 fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    try:
        return _save(fig, path, dpi)
    finally:
        plt.close(fig)
