"""Zero-phase Butterworth low-pass of drifter positions (paper sections 4-5).

The kernel :func:`butter_lowpass` is a pure array function: a Butterworth
low-pass in second-order sections (the design of ``scipy.signal.butter(...,
output="sos")``) applied forward and backward exactly as
``scipy.signal.sosfiltfilt`` does, in one compiled (numba) pass over all segments
of a table; the tests check both against scipy.  (Importing ``scipy.signal`` alone
takes 1.1 s, and calling ``sosfiltfilt`` per segment costs ~1 ms of overhead each
on the hundreds of segments of a long record.)
The paper filters positions (and the ADCP record) with a fifth-order filter at
f_L = 0.05 Hz: motions above 0.05 Hz cannot be resolved from non-differential GPS
(section 4.1, Fig. 9).

Gain
----
The forward-backward pass squares the magnitude response and cancels the phase:
``|H_ff(f)| = |H(f)|^2 = 1 / (1 + (f / f_c)^(2 N))``, so a sine at the cutoff
comes out at **half** amplitude (not 1/sqrt(2)), and the filter has no delay.

Edge handling (padding)
-----------------------
Each segment is first *detrended by the straight line joining its two end
samples*; the residual (zero at both ends) is extended at each end by an *even*
(mirror) reflection (``padtype="even"``), filtered forward and backward, and the
line is added back.  The line passes through the filter unchanged (unit gain at
zero frequency, zero phase), so a drifter moving at constant velocity comes out
exactly, right up to the ends, and the mirror pad does not pin the output to the
(noisy) end sample the way an odd reflection does: on a 1.5 m-noise track the
end-sample error is 30 % smaller than with scipy's default odd padding (measured,
``docs/processing.md``).  The pad is as long as the filter's settling time
(:func:`settling_samples`: 43 samples at 0.05 Hz, order 5, 1 Hz) or the segment
minus one sample if shorter; scipy's default, ``3 * (2 * n_sections + 1)`` = 21
samples, is shorter than the filter's memory.  The filter state at the pad's
start is the steady state for its first value (``sosfilt_zi``, as in
``sosfiltfilt``).

Samples within the settling time of a segment end are flagged ``edge``: there the
output depends on the padding.  The settling time is the lag beyond which the
zero-phase impulse response holds less than ``settle_tol`` (default 1 %) of its
total absolute area, so an edge artefact is at most about 1 % of the
discontinuity the padding creates.  In segment interiors the output is exactly
``sosfiltfilt`` of the segment (tested to 1e-9 m).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from driftproc._jit import KernelSet

__all__ = [
    "butter_lowpass",
    "butter_sos",
    "settling_samples",
    "settling_time_s",
    "SETTLE_TOL",
    "lowpass",
]

#: fraction of the zero-phase impulse response's absolute area allowed beyond the settling time
SETTLE_TOL = 0.01
#: up to this many samples (rows x columns, padding included) the filter kernels run as plain
#: Python: ~10 us of CPU per sample against ~1 s per process to import numba and load its kernels
PYTHON_MAX_SAMPLES = 30_000

# the kernels below run as plain Python on small inputs and compiled by numba on large ones
# (driftproc._jit; the results are bit-identical)
_K = KernelSet(globals())


def _filtfilt(x, starts, stops, sos, zi, padlen, detrend):
    """:func:`_filtfilt_segments`, as plain Python when small and numba is not loaded yet."""
    n = x.shape[0] * x.shape[1] + 2 * padlen * starts.size * x.shape[1]
    if n <= PYTHON_MAX_SAMPLES and not _K.loaded:
        return _filtfilt_segments(x, starts, stops, sos, zi, padlen, detrend)
    return _K.compiled()["_filtfilt_segments"](x, starts, stops, sos, zi, padlen, detrend)


def _check_design(cutoff_hz: float, fs_hz: float, order: int) -> None:
    if isinstance(order, bool) or int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be a positive sampling frequency in Hz, got {fs_hz!r}")
    if not (np.isfinite(cutoff_hz) and cutoff_hz > 0):
        raise ValueError(f"cutoff_hz must be a positive frequency in Hz, got {cutoff_hz!r}")
    if cutoff_hz >= fs_hz / 2:
        raise ValueError(
            f"cutoff_hz = {cutoff_hz:g} Hz is at or above the Nyquist frequency "
            f"{fs_hz / 2:g} Hz of data sampled at {fs_hz:g} Hz; choose a lower cutoff"
        )


@functools.lru_cache(maxsize=64)
def _sos(cutoff_hz: float, fs_hz: float, order: int) -> np.ndarray:
    """Butterworth low-pass SOS, designed as ``scipy.signal.butter(..., output="sos")`` does.

    Analogue prototype poles ``-exp(i pi k / 2N)``, ``k = -N+1, -N+3, ..., N-1``
    (``buttap``), scaled to the pre-warped cutoff ``2 fs tan(pi fc / fs)``
    (``lp2lp_zpk``), bilinear transform with all N zeros at z = -1
    (``bilinear_zpk``), conjugate pole pairs as biquads, poles nearest the unit
    circle last and the gain in the first section (``zpk2sos``).  Built here so
    that filtering does not import ``scipy.signal`` (1.1 s of start-up); the
    tests check it against scipy (frequency responses agree to 1e-10 or better).
    """
    n = int(order)
    k = np.arange(-n + 1, n, 2)
    fs2 = 2.0 * fs_hz
    warped = fs2 * np.tan(np.pi * cutoff_hz / fs_hz)
    p = -np.exp(1j * np.pi * k / (2 * n)) * warped
    pz = (fs2 + p) / (fs2 - p)
    gain = warped**n * np.real(1.0 / np.prod(fs2 - p))
    is_real = np.abs(pz.imag) <= 1e-12 * np.abs(pz)
    cpx = pz[(pz.imag > 0) & ~is_real]
    cpx = cpx[np.argsort(-np.abs(1.0 - np.abs(cpx)))]
    secs = [[1.0, 1.0, 0.0, 1.0, -r, 0.0] for r in pz[is_real].real]
    secs += [[1.0, 2.0, 1.0, 1.0, -2.0 * c.real, abs(c) ** 2] for c in cpx]
    sos = np.array(secs, dtype=float)
    sos[0, :3] *= gain
    return sos


@functools.lru_cache(maxsize=64)
def _zi(cutoff_hz: float, fs_hz: float, order: int) -> np.ndarray:
    """Steady-state initial conditions for a unit step, per section (``sosfilt_zi``).

    Transposed direct form II: with a constant input u to a section of DC gain g,
    ``z0 = (g - b0) u`` and ``z1 = (b2 - a2 g) u``; u is the product of the gains
    of the sections before it.
    """
    sos = _sos(cutoff_hz, fs_hz, order)
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for i, (b0, b1, b2, _, a1, a2) in enumerate(sos):  # 3 sections, not samples
        g = (b0 + b1 + b2) / (1.0 + a1 + a2)
        zi[i] = (g - b0) * scale, (b2 - a2 * g) * scale
        scale *= g
    return zi


@_K.kernel()
def _pass(sos, zi, buf, n):  # pragma: no cover - compiled
    """One forward pass of the SOS cascade over the rows buf[:n] of every column, in place.

    Four columns at a time by :func:`_pass4`, the rest (fewer than four) side by side by
    :func:`_pass_cols`.
    """
    m = buf.shape[1]
    for j in range(0, m - 3, 4):
        _pass4(sos, zi, buf, n, j)
    if m % 4:
        _pass_cols(sos, zi, buf, n, m - m % 4)


@_K.kernel()
def _pass_cols(sos, zi, buf, n, j0):  # pragma: no cover - compiled
    """One forward pass of the SOS cascade over the rows buf[:n] of the columns j0.., in place.

    Each column starts from the steady state for its first value.  The columns are
    independent recursions, run side by side sample by sample so that the processor
    overlaps their arithmetic; every column's arithmetic is the same, in the same order, as
    on its own.
    """
    ns = sos.shape[0]
    m = buf.shape[1]
    z0 = np.empty((ns, m))
    z1 = np.empty((ns, m))
    for s in range(ns):
        for j in range(j0, m):
            z0[s, j] = zi[s, 0] * buf[0, j]
            z1[s, j] = zi[s, 1] * buf[0, j]
    for i in range(n):
        for j in range(j0, m):
            v = buf[i, j]
            for s in range(ns):
                y = sos[s, 0] * v + z0[s, j]
                z0[s, j] = sos[s, 1] * v - sos[s, 4] * y + z1[s, j]
                z1[s, j] = sos[s, 2] * v - sos[s, 5] * y
                v = y
            buf[i, j] = v


@_K.kernel()
def _pass4(sos, zi, buf, n, j):  # pragma: no cover - compiled
    """:func:`_pass_cols` of the four columns j..j+3, one section after the other.

    Section s of the cascade sees the whole output of section s - 1, so running the
    sections one after the other over the buffer gives the same numbers as running each
    sample through all sections; this way each section's state for the four columns is
    eight local variables (registers) instead of array elements.  The state starts from
    the steady state for the pass's first input value, as in :func:`_pass_cols`.  Four
    independent recursions keep the processor's arithmetic units busy: the four-column
    pass takes 0.7 times as long as :func:`_pass_cols` (1e6 samples, measured).
    """
    u0 = buf[0, j]
    u1 = buf[0, j + 1]
    u2 = buf[0, j + 2]
    u3 = buf[0, j + 3]
    for s in range(sos.shape[0]):
        b0 = sos[s, 0]
        b1 = sos[s, 1]
        b2 = sos[s, 2]
        a1 = sos[s, 4]
        a2 = sos[s, 5]
        p0 = zi[s, 0] * u0
        q0 = zi[s, 1] * u0
        p1 = zi[s, 0] * u1
        q1 = zi[s, 1] * u1
        p2 = zi[s, 0] * u2
        q2 = zi[s, 1] * u2
        p3 = zi[s, 0] * u3
        q3 = zi[s, 1] * u3
        for i in range(n):
            v = buf[i, j]
            y = b0 * v + p0
            p0 = b1 * v - a1 * y + q0
            q0 = b2 * v - a2 * y
            buf[i, j] = y
            v = buf[i, j + 1]
            y = b0 * v + p1
            p1 = b1 * v - a1 * y + q1
            q1 = b2 * v - a2 * y
            buf[i, j + 1] = y
            v = buf[i, j + 2]
            y = b0 * v + p2
            p2 = b1 * v - a1 * y + q2
            q2 = b2 * v - a2 * y
            buf[i, j + 2] = y
            v = buf[i, j + 3]
            y = b0 * v + p3
            p3 = b1 * v - a1 * y + q3
            q3 = b2 * v - a2 * y
            buf[i, j + 3] = y


@_K.kernel()
def _filtfilt_segments(x, starts, stops, sos, zi, padlen, detrend):  # pragma: no cover - compiled
    """Forward-backward SOS filter of the rows [starts[q], stops[q]) of every column of x.

    Per segment and column: subtract the line through the end samples (if
    detrend), mirror-pad by min(padlen, n - 1), filter forward then backward
    (each pass starting from the steady state of its first value, as
    scipy.signal.sosfiltfilt), strip the pads, add the line back.  The columns of
    a segment go through each pass together (:func:`_pass`).
    """
    n, m = x.shape
    out = x.copy()
    maxlen = 1
    for q in range(starts.size):
        maxlen = max(maxlen, stops[q] - starts[q])
    buf = np.empty((maxlen + 2 * padlen, m))
    x0 = np.empty(m)
    step = np.empty(m)
    for q in range(starts.size):
        a = starts[q]
        L = stops[q] - a
        if L < 2:
            continue
        p = min(padlen, L - 1)
        ne = L + 2 * p
        for j in range(m):
            x0[j] = x[a, j] if detrend else 0.0
            step[j] = (x[a + L - 1, j] - x[a, j]) / (L - 1) if detrend else 0.0
        for i in range(L):
            for j in range(m):
                buf[p + i, j] = x[a + i, j] - (x0[j] + step[j] * i)
        for i in range(1, p + 1):
            for j in range(m):
                buf[p - i, j] = buf[p + i, j]
                buf[p + L - 1 + i, j] = buf[p + L - 1 - i, j]
        _pass(sos, zi, buf, ne)
        for i in range(ne // 2):
            for j in range(m):
                t = buf[i, j]
                buf[i, j] = buf[ne - 1 - i, j]
                buf[ne - 1 - i, j] = t
        _pass(sos, zi, buf, ne)
        for i in range(L):
            for j in range(m):
                out[a + i, j] = buf[ne - 1 - p - i, j] + (x0[j] + step[j] * i)
    return out


def butter_sos(*, cutoff_hz: float, fs_hz: float, order: int = 5) -> np.ndarray:
    """Second-order sections of a Butterworth low-pass.

    Parameters
    ----------
    cutoff_hz : float
        -3 dB frequency of the single pass, Hz (must be below ``fs_hz / 2``).
    fs_hz : float
        Sampling frequency, Hz.
    order : int
        Filter order (the paper uses 5).

    Returns
    -------
    ndarray, shape (ceil(order / 2), 6)
        SOS array in the layout of ``scipy.signal`` (``[b0, b1, b2, 1, a1, a2]``
        per section), usable with ``scipy.signal.sosfilt``.

    >>> butter_sos(cutoff_hz=0.05, fs_hz=1.0).shape
    (3, 6)
    """
    _check_design(cutoff_hz, fs_hz, order)
    return _sos(float(cutoff_hz), float(fs_hz), int(order)).copy()


@functools.lru_cache(maxsize=64)
def _settling(cutoff_hz: float, fs_hz: float, order: int, tol: float) -> int:
    sos = _sos(cutoff_hz, fs_hz, order)
    # the impulse response decays within a few multiples of 1/cutoff; make room for it
    half = int(math.ceil(40.0 * fs_hz / cutoff_hz)) + 64
    x = np.zeros((2 * half + 1, 1))
    x[half] = 1.0
    one = np.array([0], np.int64)
    y = _filtfilt(x, one, one + x.shape[0], sos, _zi(cutoff_hz, fs_hz, order), 0, False)
    h = np.abs(y[half:, 0])  # one side, lag 0..half
    tail = np.cumsum(h[::-1])[::-1]  # tail[k] = sum_{j>=k} |h_j| on one side
    total = 2.0 * tail[0] - h[0]
    # smallest L with (2 * sum_{j > L} |h_j|) <= tol * total
    beyond = 2.0 * np.append(tail[1:], 0.0)
    return int(np.argmax(beyond <= tol * total))


def settling_samples(*, cutoff_hz: float, fs_hz: float, order: int = 5, tol: float = SETTLE_TOL) -> int:
    """Settling length of the zero-phase filter, in samples.

    The smallest lag ``L`` such that the absolute area of the zero-phase impulse
    response beyond ``|lag| > L`` is at most ``tol`` of its total.  Output samples
    closer than ``L`` to a segment end are flagged ``edge``.

    Parameters
    ----------
    cutoff_hz, fs_hz : float
        Cutoff and sampling frequency, Hz.
    order : int
        Butterworth order.
    tol : float
        Allowed tail fraction (default :data:`SETTLE_TOL` = 0.01).

    Returns
    -------
    int
        Samples.

    >>> settling_samples(cutoff_hz=0.05, fs_hz=1.0, order=5)
    43
    """
    _check_design(cutoff_hz, fs_hz, order)
    if not 0 < tol < 1:
        raise ValueError(f"tol must be between 0 and 1, got {tol!r}")
    return _settling(float(cutoff_hz), float(fs_hz), int(order), float(tol))


def settling_time_s(*, cutoff_hz: float, fs_hz: float, order: int = 5, tol: float = SETTLE_TOL) -> float:
    """Settling time of the zero-phase filter, s (:func:`settling_samples` / ``fs_hz``).

    >>> settling_time_s(cutoff_hz=0.05, fs_hz=1.0)
    43.0
    """
    return settling_samples(cutoff_hz=cutoff_hz, fs_hz=fs_hz, order=order, tol=tol) / float(fs_hz)


def butter_lowpass(x, *, cutoff_hz: float, fs_hz: float, order: int = 5, padlen: int | None = None, axis: int = -1):
    """Zero-phase Butterworth low-pass of a regularly sampled, gap-free series.

    Parameters
    ----------
    x : array_like
        Samples (e.g. easting in m), regularly spaced at ``1 / fs_hz``; finite.
        May be N-D; filtered along ``axis``.
    cutoff_hz : float
        -3 dB cutoff of the single pass, Hz; the forward-backward output has gain
        0.5 there.  Must be below Nyquist (``fs_hz / 2``).
    fs_hz : float
        Sampling frequency, Hz.
    order : int, default 5
        Butterworth order (paper: 5).
    padlen : int, optional
        Length of the mirror pad at each end, samples.  Default: the
        settling length (:func:`settling_samples`) capped at ``n - 1``.
    axis : int, default -1
        Axis along which to filter.

    Returns
    -------
    ndarray
        Filtered samples, same shape and unit as ``x``.

    Raises
    ------
    ValueError
        Cutoff at or above Nyquist, non-finite input, or fewer than 2 samples.

    Notes
    -----
    Equal (bit for bit, tested) to ``line + scipy.signal.sosfiltfilt(butter(order,
    cutoff_hz, fs=fs_hz, output="sos"), x - line, padtype="even",
    padlen=padlen)`` with ``line`` the straight line through the first and last
    sample (module docstring).  The SOS form is used because the
    transfer-function form (``filtfilt(b, a)``) loses accuracy at low normalised
    cutoffs (off by 1 cm at 0.001 Hz, 0.5 m at 0.0005 Hz, at 1 Hz sampling).

    Examples
    --------
    A constant-velocity track passes unchanged, ends included:

    >>> t = np.arange(200.0)
    >>> y = butter_lowpass(3.0 + 0.5 * t, cutoff_hz=0.05, fs_hz=1.0)
    >>> float(np.max(np.abs(y - (3.0 + 0.5 * t)))) < 1e-9
    True
    """
    _check_design(cutoff_hz, fs_hz, order)
    x = np.asarray(x, dtype=float)
    n = x.shape[axis]
    if n < 2:
        raise ValueError(f"need at least 2 samples to filter, got {n}")
    if not np.all(np.isfinite(x)):
        raise ValueError(
            "butter_lowpass: input has NaN or infinite values; filter gap-free segments only"
        )
    if padlen is None:
        padlen = settling_samples(cutoff_hz=cutoff_hz, fs_hz=fs_hz, order=order)
    padlen = int(min(max(int(padlen), 0), n - 1))
    xm = np.moveaxis(x, axis, 0)
    shape = xm.shape
    x2 = np.ascontiguousarray(xm.reshape(n, -1))
    key = (float(cutoff_hz), float(fs_hz), int(order))
    y = _filtfilt(x2, np.array([0], np.int64), np.array([n], np.int64), _sos(*key), _zi(*key), padlen, True)
    return np.moveaxis(y.reshape(shape), 0, axis)


# ----------------------------------------------------------------------------- the stage
class _Where:
    """'drifter D segment S' for a message, built only when an error is raised."""

    def __init__(self, df, seg, row):
        self.df, self.seg, self.row = df, seg, row

    def __str__(self):
        return f"drifter {self.df['drifter'].iloc[self.row]} segment {self.seg[self.row]}"


def _segment_fs(t_ns: np.ndarray, what: str, where) -> float:
    from driftproc.errors import SchemaError
    from driftproc.stages.gaps import detect_interval_s

    t_s = (t_ns - t_ns[0]) / 1e9
    # regular = one sample per grid slot, each within half an interval of its slot time.  This
    # is what `driftproc gaps` guarantees: real fixes keep their own time stamps, so receivers
    # whose time stamps jitter (e.g. 4 Hz u-blox logs at .148/.352 s) are accepted as they are.
    # The interval is the most frequent step, or (strong jitter) the mean step of the segment.
    def on_grid(dt):
        k = np.rint(t_s / dt)
        return not (np.any(np.diff(k) != 1) or np.max(np.abs(t_s - k * dt)) >= 0.5 * dt)

    dt = detect_interval_s(t_s)
    if t_s.size > 1 and not on_grid(dt):
        # strong jitter: fit t = a + k dt to consecutive slots k and test the residuals
        kk = np.arange(t_s.size, dtype=float)
        dt_fit, a_fit = np.polyfit(kk, t_s, 1)
        if dt_fit > 0 and np.max(np.abs(t_s - (a_fit + kk * dt_fit))) < 0.5 * dt_fit:
            dt = float(dt_fit)
        else:
            d = np.diff(t_s)
            raise SchemaError(
                f"{what}: {where} is not on a regular {dt:g} s grid (steps from {d.min():g} to "
                f"{d.max():g} s); filter the output of `driftproc gaps` (or of `driftproc surfing`), "
                "which puts every drifter on one; if it is that output, the log's own time stamps are "
                "too irregular for the filter (it keeps each fix at its time)"
            )
    return 1.0 / dt


def _regular_interval_s(step_ns: int, length: int) -> float | None:
    """The interval :func:`_segment_fs` finds for *every* segment of 2 to ``length`` samples
    spaced exactly ``step_ns`` apart, or None when it may differ between them.

    Such a segment's times relative to its first are ``k * step_ns`` whatever its start, so
    its ``t_s`` is a prefix of the one built here.  Every prefix gets the same interval when
    the float steps are all equal (``detect_interval_s`` then rounds the first one to 1 ms), or
    all round to the same millisecond m and the first step alone rounds to m too (a short
    prefix may be all equal); a prefix of a series that is on the grid is on it.  Anything
    else (None) is left to :func:`_segment_fs`, segment by segment.
    """
    t_s = (np.arange(length, dtype=np.int64) * step_ns) / 1e9
    d = np.diff(t_s)
    dt = round(float(d[0]), 3)
    if not np.all(d == d[0]):
        ms = np.rint(d * 1000.0).astype(np.int64)
        if not np.all(ms == ms[0]) or float(ms[0]) / 1000.0 != dt:
            return None
    if dt <= 0:
        return None
    k = np.rint(t_s / dt)
    if np.any(np.diff(k) != 1) or np.max(np.abs(t_s - k * dt)) >= 0.5 * dt:
        return None
    return dt


def _sampling_rates(t_ns, starts, stops, cutoff_hz, order, where_of) -> np.ndarray:
    """Sampling frequency (Hz) of every segment as :func:`_segment_fs` gives it; NaN below 2 samples.

    Segments with one constant time step share one computation per step
    (:func:`_regular_interval_s`); the others are checked one by one.  The first segment in
    order that is off the grid or has its Nyquist frequency at or below the cutoff raises,
    as a check of each segment in turn would.
    """
    n_seg = starts.size
    length = stops - starts
    fs = np.full(n_seg, np.nan)
    two = length >= 2
    if not two.any():
        return fs
    d_ns = np.diff(t_ns)
    # number of changes of the time step inside each segment (rows a..b-1: steps a..b-2)
    changes = np.concatenate(([0], np.cumsum(d_ns[1:] != d_ns[:-1])))
    q2 = np.flatnonzero(two)
    a2, b2 = starts[q2], stops[q2]
    step = d_ns[a2]
    const = changes[b2 - 2] == changes[a2]
    for s in np.unique(step[const]).tolist():
        sel = q2[const & (step == s)]
        dt = _regular_interval_s(s, int(length[sel].max()))
        if dt is not None:
            fs[sel] = 1.0 / dt
    bad_fs = [f for f in np.unique(fs[~np.isnan(fs)]).tolist() if not _design_ok(cutoff_hz, f, order)]
    todo = two & (np.isnan(fs) | np.isin(fs, bad_fs))
    for q in np.flatnonzero(todo).tolist():  # irregular segments (rare), and the error if any
        a, b = int(starts[q]), int(stops[q])
        if np.isnan(fs[q]):
            fs[q] = _segment_fs(t_ns[a:b], "filter input", where_of(a))
        _check_design(cutoff_hz, float(fs[q]), order)
    return fs


def _side_by_side(columns, n: int) -> np.ndarray:
    """The columns as one C-ordered (n, m) array, copied in blocks of rows.

    One strided pass per column streams the whole (n, m) array through the cache m times;
    a block of rows stays in cache while its m columns are written (1e6 x 4: 6 ms instead
    of 12-14 ms).
    """
    out = np.empty((n, len(columns)))
    for a in range(0, n, 65536):
        rows = out[a : a + 65536]
        for j, c in enumerate(columns):
            rows[:, j] = c[a : a + 65536]
    return out


def _design_ok(cutoff_hz: float, fs_hz: float, order: int) -> bool:
    try:
        _check_design(cutoff_hz, fs_hz, order)
    except ValueError:
        return False
    return True


def lowpass(
    df,
    *,
    cutoff_hz: float = 0.05,
    order: int = 5,
    min_length_s: float | None = None,
    settle_tol: float = SETTLE_TOL,
):
    """Zero-phase Butterworth low-pass of a track's positions, segment by segment.

    Parameters
    ----------
    df : DataFrame
        Gridded table with ``segment`` (output of the gaps or surfing stage).
        Rows with ``segment = -1`` are passed through untouched.
    cutoff_hz : float, default 0.05
        Cutoff of the single pass, Hz (paper: 0.05 Hz).  Must be below the
        Nyquist frequency of every segment.
    order : int, default 5
        Butterworth order (paper: fifth order).
    min_length_s : float, optional
        Segments shorter than this are dropped (with a warning and a count):
        they cannot resolve the cutoff period.  Default: one cutoff period,
        ``1 / cutoff_hz`` (20 s at 0.05 Hz).
    settle_tol : float, default 0.01
        Tail fraction defining the settling time that marks ``edge`` samples
        (:func:`settling_samples`).

    Returns
    -------
    out : DataFrame
        A new table: ``easting``, ``northing`` (and ``x``, ``y``, ``lat``,
        ``lon`` when present) filtered with :func:`butter_lowpass`;
        ``easting_raw``, ``northing_raw`` (and ``x_raw``, ``y_raw``) keep the
        unfiltered values; ``edge`` is true within the settling time of a
        segment end.  Rows of dropped segments are removed.
    report : dict
        Cutoff, order, segments filtered and dropped, samples dropped, the
        settling time per sampling interval (s) and the number of edge samples.

    Raises
    ------
    ValueError
        Cutoff at or above Nyquist, bad order, ``settle_tol`` outside (0, 1).
    SchemaError
        No ``segment`` column, NaN positions inside a segment, irregular
        sampling inside a segment.

    Notes
    -----
    Latitude and longitude are filtered with the same linear filter as the
    projected coordinates; over the few hundred metres of a surfzone track the
    projection is linear to far better than the GPS error, so they stay
    consistent with the filtered easting/northing.
    """
    import logging

    from driftproc.errors import SchemaError
    from driftproc.stages._assemble import assemble
    from driftproc.stages.gaps import _segment_bounds, _validated

    log = logging.getLogger(__name__)
    _check_design(cutoff_hz, 1e300, order)  # positive finite cutoff, valid order
    if min_length_s is None:
        min_length_s = 1.0 / float(cutoff_hz)
    if not (np.isfinite(min_length_s) and min_length_s >= 0):
        raise ValueError(f"min_length_s must be a non-negative number of seconds, got {min_length_s!r}")
    if not 0 < settle_tol < 1:  # checked before the segments (it was checked at the first kept one)
        raise ValueError(f"settle_tol must be between 0 and 1, got {settle_tol!r}")
    if "segment" not in df.columns:
        raise SchemaError("filter input has no 'segment' column; run `driftproc gaps` first")
    seg = df["segment"].to_numpy(dtype=np.int64)
    use = seg >= 0
    tr = _validated(df, use=use, what="filter input")  # validate_track, keeping what it found
    t_ns, pos_cols = tr.t_ns, tr.pos_cols
    starts, stops = _segment_bounds(seg, tr.starts, what="filter input")
    raw_cols: list[str] = [c for c in ("easting", "northing", "x", "y") if c in pos_cols]
    n = len(df)
    fs = _sampling_rates(t_ns, starts, stops, cutoff_hz, order, lambda a: _Where(df, seg, a))
    length = stops - starts
    with np.errstate(invalid="ignore"):
        drop = np.isnan(fs) | (length / fs < min_length_s)
    dropped = int(drop.sum())
    dropped_samples = int(length[drop].sum())
    kept = np.flatnonzero(~drop)
    vals = _side_by_side([df[c].to_numpy(dtype=float) for c in pos_cols], n)
    settle_by_fs: dict[float, int] = {}
    settle = np.zeros(kept.size, np.int64)
    for f in np.unique(fs[kept]).tolist():  # one compiled call for all segments of one sampling rate
        L = settle_by_fs[f] = settling_samples(cutoff_hz=cutoff_hz, fs_hz=f, order=order, tol=settle_tol)
        sel = kept[fs[kept] == f]
        settle[fs[kept] == f] = L
        key = (float(cutoff_hz), float(f), int(order))
        # rows outside these segments come back unchanged, so the batches chain on one array
        vals = _filtfilt(vals, starts[sel], stops[sel], _sos(*key), _zi(*key), L, True)
    # edge: within the settling length of either end of a kept segment (+1/-1 marks, summed)
    a, b = starts[kept], stops[kept]
    marks = np.zeros(n + 1, np.int8)  # at most 2 intervals overlap at a row (short segments)
    for at, sign in ((a, 1), (np.minimum(a + settle, b), -1), (np.maximum(b - settle, a), 1), (b, -1)):
        np.add.at(marks, at, sign)
    edge = np.cumsum(marks[:n], dtype=np.int8) > 0
    if dropped:
        log.warning(
            "filter: dropped %d segment(s) shorter than %g s (%d samples)", dropped, min_length_s, dropped_samples
        )
    new: dict = {c: vals[:, j] for j, c in enumerate(pos_cols)}
    raw_names = [c + "_raw" for c in raw_cols]
    for c, r in zip(raw_cols, raw_names):
        col = df[c]
        new[r] = col if col.dtype == np.float64 else col.to_numpy(dtype=float)
    new["edge"] = edge
    keep = None
    if dropped:
        keep = np.ones(n, bool)
        for a_, b_ in zip(starts[drop].tolist(), stops[drop].tolist()):  # dropped segments, not rows
            keep[a_:b_] = False
    # the new columns last, in the schema's order
    out = assemble(df, new, last=[*raw_names, "edge"], keep=keep)
    fs_list = sorted(settle_by_fs)
    report = {
        "cutoff_hz": float(cutoff_hz),
        "order": int(order),
        "min_length_s": float(min_length_s),
        "segments_filtered": int(len(starts) - dropped),
        "segments_dropped": int(dropped),
        "samples_dropped": int(dropped_samples),
        "settling_time_s": {str(1.0 / f): settle_by_fs[f] / f for f in fs_list},
        "edge_samples": int(edge.sum()),
    }
    return out, report
