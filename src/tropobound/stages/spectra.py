"""The spectral stage (rule psd_batch).

Segments and classes per station, segment PSDs (Eq. 11-13), per-station datasets, the batch's segment table and partial
envelope.

Each function takes and returns xarray objects or plain data; the workflow
scripts only read inputs, call these and write outputs.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache, partial

import numpy as np
import pandas as pd
import xarray as xr

from tropobound import __version__
from tropobound.config_types import Settings, ValidationSection
from tropobound.noise.bias import window_mean_max
from tropobound.segmentation.classify import ClassifyParams
from tropobound.segmentation.segment import (
    Segment,
    SegmentParams,
    correlation_time,
    mask_faults,
    segment_station,
    whole_series,
)
from tropobound.spectral.envelope import envelope
from tropobound.spectral.psd import PSD_CONVENTION, SegmentSpectrum, frequency_grid, max_lag_samples, segment_psds
from tropobound.stages.parallel import fan_out

__all__ = [
    "SpectralParams",
    "STAT_COLUMNS",
    "segment_fleet",
    "fleet_segment_psds",
    "batch_spectra",
    "station_spectra",
    "segments_table",
    "batch_envelope",
    "unstable_envelope",
]


@dataclass(frozen=True)
class SpectralParams:
    """Parameters of the segment and PSD stage (all times in s)."""

    T1: float
    T2: float
    estimator: str = "prewhitened"
    pad_factor: int = 4
    confidence: float = 0.0  # 0: the envelope of the estimates; p: of their upper p confidence limits
    segmentation: SegmentParams = field(default_factory=lambda: SegmentParams(method="none"))
    classification: ClassifyParams = field(default_factory=ClassifyParams)

    @classmethod
    def from_settings(cls, settings: Settings) -> SpectralParams:
        """Build the parameters from the ``window``, ``psd``, ``segmentation`` and ``classification`` settings."""
        return cls(
            T1=settings.window.T1_s,
            T2=settings.window.T2_s,
            estimator=settings.psd.estimator,
            pad_factor=settings.psd.pad_factor,
            confidence=settings.psd.confidence,
            segmentation=settings.segmentation,
            classification=settings.classification,
        )

    def min_valid(self, dt: float, factor: float) -> int:
        """Fewest valid samples a station needs: ``factor`` times the lag range ``T2``."""
        return int(np.ceil(factor * max_lag_samples(self.T2, dt)))

    def contract_limits(self, validation: ValidationSection) -> dict:
        """Return the data contract's limits for this window, as the validation functions take them.

        :func:`tropobound.io.residuals.validate_residuals` and ``validate_source`` (the library and rule
        ``validate_residuals``): the fewest valid samples (``validation.min_valid_factor`` times ``T2``), the ACF's
        lag range, the bias window ``T1`` in samples (each a function of the sample interval, s) and the
        plausibility limits.
        """
        from tropobound.io.residuals import Plausibility

        return {
            "min_valid": lambda dt: self.min_valid(dt, validation.min_valid_factor),
            "max_lag": lambda dt: max_lag_samples(self.T2, dt),
            "bias_window": lambda dt: round(self.T1 / dt),
            "plausibility": Plausibility.from_config(validation),
        }


#: Segments per vectorised Eq. 13 call: about 4 MB each of padded FFT work per year of 5-min data, so
#: a PSD job's memory does not grow with its batch.
ROWS_PER_TASK = 8

#: Attributes of the ``unstable_frequency`` coordinate, per station and in the envelope.
UNSTABLE_FREQUENCY_ATTRS = {"units": "Hz", "long_name": "geometric centre of the unstable segments' periodogram bins"}

STAT_COLUMNS = {
    "tau_s": ("s", "correlation time used for the minimum length"),
    "eq3_ratio": ("1", "Eq. 3 ratio tau |d ln R(0)/dt|"),
    "trend_t": ("1", "t-statistic of the variance trend"),
    "plaw_alpha": ("1", "exponent of the power law fitted to the station's PSD"),
    "plaw_cost_ratio": ("1", "power-law over FOGM fit cost of the station's PSD (< 0.3: unstable)"),
    "meets_min_length": ("1", "1 if the segment spans >= 10 correlation times"),
    "step_m": ("m", "mean step of a fault"),
    "fault_z": ("1", "fault statistic: matched filter of a box-shaped mean change, normal without a fault"),
    "detection_delay_s": ("s", "time from a fault's start to a real-time monitor's alarm (past data only)"),
}


def _station_dataset(
    station: xr.Dataset, segs: list[Segment], spec: SegmentSpectrum, params: SpectralParams
) -> xr.Dataset:
    """Assemble one station's output from its segments' rows of a :class:`SegmentSpectrum`."""
    x = station["residual"].values
    t = station["time"].values
    dt = float(station.attrs["sample_interval_s"])
    name = str(station["station"].values)
    masked = mask_faults(x, segs)
    # a fault's own statistics are of its epochs; every other segment's exclude all faults
    seg_x = [x[s.start : s.stop] if not s.in_envelope else masked[s.start : s.stop] for s in segs]
    upper = _upper_limits(spec, dt, params) if params.confidence else {}
    unstable, f_unstable = _unstable_periodograms(seg_x, segs, dt, params)
    return xr.Dataset(
        {
            **_spectrum_variables(spec, t, segs, upper, unstable),
            **_segment_statistics(seg_x, segs, spec, dt, params),
        },
        coords=_station_coords(station, spec, f_unstable, name, dt),
        attrs={
            "Conventions": "CF-1.8",
            "title": f"tropobound segment PSDs of station {name}",
            "psd_convention": PSD_CONVENTION,
            "estimator": params.estimator,
            "window": "Langel (Eq. 11-12)",
            "window_T1_s": params.T1,
            "window_T2_s": params.T2,
            "sample_interval_s": dt,
            "tropobound_version": __version__,
        },
    )


def _spectrum_variables(spec: SegmentSpectrum, t: np.ndarray, segs: list[Segment], upper: dict, unstable: dict) -> dict:
    """Return the segments' PSDs, ACFs, valid pairs and where each segment lies on the time grid.

    With the PSDs' ``upper`` limits and the ``unstable`` periodograms.
    """
    return {
        "psd": (
            ("segment", "frequency"),
            spec.psd,
            {
                "units": "m2 Hz-1",
                "long_name": "segment PSD of the Langel-windowed ACF (Eq. 13)",
                "psd_convention": PSD_CONVENTION,
            },
        ),
        **upper,
        **unstable,
        "acf": (("segment", "lag"), spec.acf, {"units": "m2", "long_name": "ACF of the segment fed to Eq. 13"}),
        "n_pairs": (("segment", "lag"), spec.n_pairs, {"units": "1", "long_name": "valid pairs per lag"}),
        "segment_start": ("segment", t[[s.start for s in segs]], {"long_name": "first epoch of the segment"}),
        "segment_end": ("segment", t[[s.stop - 1 for s in segs]], {"long_name": "last epoch of the segment"}),
        "n_valid": ("segment", np.asarray(spec.n_valid), {"units": "1", "long_name": "valid samples"}),
        "first_index": (
            "segment",
            np.array([s.start for s in segs], dtype=np.int64),
            {"units": "1", "long_name": "index of the segment's first epoch on the validated time grid"},
        ),
        "n_samples": (
            "segment",
            np.array([s.stop - s.start for s in segs]),
            {"units": "1", "long_name": "epochs spanned"},
        ),
    }


def _segment_statistics(
    seg_x: list[np.ndarray], segs: list[Segment], spec: SegmentSpectrum, dt: float, params: SpectralParams
) -> dict:
    """Each segment's mean, spread, correlation time, classification and the statistics of :data:`STAT_COLUMNS`."""
    return {
        "mean": (
            "segment",
            np.array([np.nanmean(v) if np.isfinite(v).any() else np.nan for v in seg_x]),
            {"units": "m", "long_name": "mean (removed before the ACF: a bias is not part of the FOGM model)"},
        ),
        "max_window_mean": (
            "segment",
            np.array([window_mean_max(v, round(params.T1 / dt)) for v in seg_x]),
            {"units": "m", "long_name": "largest |mean| over a moving window of T1 (noise.bias)"},
        ),
        "std": (
            "segment",
            np.array([np.nanstd(v) if np.isfinite(v).any() else np.nan for v in seg_x]),
            {"units": "m", "long_name": "standard deviation (fault epochs of other segments excluded)"},
        ),
        "correlation_time": (
            "segment",
            np.array([correlation_time(a, dt) if np.isfinite(a[0]) else np.nan for a in spec.acf]),
            {"units": "s", "long_name": "1/e correlation time of the segment ACF"},
        ),
        "prewhiten_phi": (
            "segment",
            np.asarray(spec.prewhiten_phi),
            {"units": "1", "long_name": "prewhitening coefficient (0: direct Eq. 13)"},
        ),
        "category": (
            "segment",
            np.array([s.category for s in segs], dtype=object),
            {"long_name": "classification"},
        ),
        "reason": (
            "segment",
            np.array([s.reason for s in segs], dtype=object),
            {"long_name": "reason for the classification"},
        ),
        "in_envelope": (
            "segment",
            np.array([s.in_envelope for s in segs], dtype=np.int8),
            {"units": "1", "long_name": "1 if the segment enters the envelope (not a fault)"},
        ),
        **{
            k: ("segment", np.array([float(s.stats.get(k, np.nan)) for s in segs]), {"units": u, "long_name": ln})
            for k, (u, ln) in STAT_COLUMNS.items()
        },
    }


def _station_coords(station: xr.Dataset, spec: SegmentSpectrum, f_unstable: np.ndarray, name: str, dt: float) -> dict:
    """Return the output's coordinates: segment, frequency, lag, and the station's id and position."""
    K = spec.acf.shape[-1] - 1
    return {
        "segment": (
            "segment",
            np.arange(spec.acf.shape[0], dtype=np.int32),
            {"long_name": "segment index within the station"},
        ),
        "frequency": ("frequency", spec.frequency, {"units": "Hz", "long_name": "frequency"}),
        "unstable_frequency": (
            "unstable_frequency",
            f_unstable,
            UNSTABLE_FREQUENCY_ATTRS,
        ),
        "lag": ("lag", np.arange(K + 1) * dt, {"units": "s", "long_name": "lag"}),
        "station": ((), name, {"long_name": "station id"}),
        "lat": ((), float(station["lat"].values), {"units": "degrees_north", "standard_name": "latitude"}),
        "lon": ((), float(station["lon"].values), {"units": "degrees_east", "standard_name": "longitude"}),
        "height": ((), float(station["height"].values), {"units": "m", "long_name": "station height"}),
    }


def _unstable_periodograms(
    seg_x: list[np.ndarray], segs: list[Segment], dt: float, params: SpectralParams
) -> tuple[dict, np.ndarray]:
    """Unstable segments' log-binned periodograms (Section 5.2) and their upper ``params.confidence`` limits.

    An unstable (1/f^n) segment has no ACF for Eq. 13 to transform, so the
    paper bounds it with periodograms: :func:`~tropobound.spectral.psd.binned_periodogram`
    on the fleet's common bins, ``2 ceil(n/2)`` degrees of freedom for a bin
    of ``n`` Hann ordinates (as the IMU path counts them). Other segments get NaN.
    """
    from tropobound.spectral.confidence import upper_limit
    from tropobound.spectral.psd import binned_periodogram, unstable_bin_edges

    edges = unstable_bin_edges(dt)
    fc = np.sqrt(edges[:-1] * edges[1:])
    est = np.full((len(segs), fc.size), np.nan)
    dof = np.full((len(segs), fc.size), np.nan)
    for k, (s, v) in enumerate(zip(segs, seg_x)):
        if s.category == "unstable" and np.isfinite(v).sum() > 2:
            est[k], n = binned_periodogram(v, dt, edges)
            dof[k] = np.where(n > 0, 2.0 * np.ceil(n / 2.0), np.nan)
    with np.errstate(invalid="ignore"):
        up = np.where(
            np.isfinite(est), upper_limit(np.nan_to_num(est), np.nan_to_num(dof, nan=2.0), params.confidence), np.nan
        )
    return {
        "unstable_psd": (
            ("segment", "unstable_frequency"),
            est,
            {"units": "m2 Hz-1", "long_name": "log-binned periodogram of an unstable segment (NaN: not unstable)"},
        ),
        "unstable_psd_upper": (
            ("segment", "unstable_frequency"),
            up,
            {
                "units": "m2 Hz-1",
                "long_name": f"upper {params.confidence:g} confidence limit of unstable_psd (what the unstable "
                "envelope takes)",
            },
        ),
    }, fc


def _upper_limits(spec: SegmentSpectrum, dt: float, params: SpectralParams) -> dict:
    """Each segment's equivalent degrees of freedom and its PSD's upper ``params.confidence`` limit."""
    from tropobound.spectral.confidence import segment_upper_limits

    dof, up = segment_upper_limits(spec.psd, spec.n_pairs, spec.frequency, dt, params.T1, params.T2, params.confidence)
    return {
        "dof": ("segment", dof, {"units": "1", "long_name": "equivalent degrees of freedom of psd (Eq. 13)"}),
        "psd_upper": (
            ("segment", "frequency"),
            up,
            {
                "units": "m2 Hz-1",
                "long_name": f"upper {params.confidence:g} confidence limit of psd (what the envelope takes)",
                "psd_convention": PSD_CONVENTION,
            },
        ),
    }


def _segment_rows(masked: Mapping[int, np.ndarray], chunks: list[np.ndarray], rows) -> list[np.ndarray]:
    """Each chunk's non-fault segments as NaN-padded rows (its own longest segment wide), fault epochs masked.

    ``masked``: station index -> its series with fault epochs NaN. One array per chunk, built directly: no
    fleet-wide stack is allocated and then copied.
    """
    out = []
    for c in chunks:
        width = max(rows[r][1].stop - rows[r][1].start for r in c)
        X = np.full((c.size, width), np.nan)
        for k, r in enumerate(c):
            i, s = rows[r]
            X[k, : s.stop - s.start] = masked[i][s.start : s.stop]
        out.append(X)
    return out


def _segment_one(item: tuple[str, np.ndarray], dt: float, params: SpectralParams, cache_dir: str | None = None):
    name, x = item
    try:
        if not cache_dir:
            return segment_station(x, dt, params.T2, params.segmentation, params.classification)
        rows = _cached_segment_rows(cache_dir)(x, dt, params.T2, params.segmentation, params.classification)
        return [Segment(a, b, cat, reason, json.loads(stats)) for a, b, cat, reason, stats in rows]
    except Exception as exc:
        raise ValueError(f"station {name}: segmentation failed: {exc}") from exc


@lru_cache(maxsize=4)
def _cached_segment_rows(cache_dir: str):
    """:func:`_segment_rows_of`, cached in ``cache_dir`` (built once per process, not once per station)."""
    from tropobound.cache import memoize

    return memoize(_segment_rows_of, cache_dir)


def _segment_rows_of(
    x: np.ndarray, dt: float, T2: float, segmentation: SegmentParams, classification: ClassifyParams
) -> list[tuple]:
    """:func:`segment_station` as ``(start, stop, category, reason, stats as JSON)`` rows, which the cache keeps."""
    segs = segment_station(x, dt, T2, segmentation, classification)
    return [(s.start, s.stop, s.category, s.reason, json.dumps(s.stats, default=float)) for s in segs]


def segment_fleet(
    ds: xr.Dataset,
    params: SpectralParams,
    threads: int = 1,
    scheduler: str | None = None,
    cache_dir: str | None = None,
) -> dict[str, list[Segment]]:
    """:func:`tropobound.segment.segment_station` for every station, in parallel (:func:`~.parallel.fan_out`).

    With ``cache_dir``, a station whose samples, sample interval and settings are unchanged gets its segments
    back from the cache (:mod:`tropobound.cache`) without the change-point search (nor its library's import).
    """
    dt = float(ds.attrs["sample_interval_s"])
    x = ds["residual"].values
    names = [str(s) for s in ds["station"].values]
    one = partial(_segment_one, dt=dt, params=params, cache_dir=cache_dir)
    out = fan_out(one, list(zip(names, x)), threads, scheduler)
    return dict(zip(names, out))


def _psd_chunk(X: np.ndarray, dt: float, params: SpectralParams) -> SegmentSpectrum:
    kw = {"estimator": params.estimator, "pad_factor": params.pad_factor, "workers": 1}
    return segment_psds(X, dt, params.T1, params.T2, **kw)


def fleet_segment_psds(
    ds: xr.Dataset,
    params: SpectralParams,
    threads: int = 1,
    segments: Mapping[str, list[Segment]] | None = None,
    scheduler: str | None = None,
    cache_dir: str | None = None,
) -> tuple[list[list[Segment]], SegmentSpectrum]:
    """Segment PSDs (Eq. 11-13) of every segment of every station, in parallel (:func:`~.parallel.fan_out`).

    The non-fault segments of all stations are sorted by length and cut into
    chunks of at most ``ROWS_PER_TASK`` (and at least one chunk per thread);
    each chunk is one vectorised :func:`segment_psds` call on its segments as
    NaN-padded rows (padding is missing data to the estimator, so it changes
    nothing), whose large-array FFTs release the GIL.

    Parameters
    ----------
    ds : xarray.Dataset
        Validated residuals (``residual`` in m on ``station, time``).
    params : SpectralParams
    threads : int
        Dask worker threads.
    segments : mapping of station id to list of Segment, optional
        Default: :func:`segment_fleet` with ``params.segmentation``.
    scheduler : str, optional
        ``dask.scheduler``: ``"threads"`` or a ``distributed`` address.
    cache_dir : str, optional
        :mod:`tropobound.cache` directory: a segment whose samples (fault epochs masked), sample interval and
        estimator settings are unchanged gets its estimate back, and only the others are computed (a grown
        record recomputes its open last segment and the new ones).

    Returns
    -------
    segments : list of list of Segment
        Per station, in the order of ``ds.station``.
    spectra : SegmentSpectrum
        One row per non-fault segment, stations in order.
    """
    dt = float(ds.attrs["sample_interval_s"])
    x = ds["residual"].values
    names = [str(s) for s in ds["station"].values]
    if segments is None:
        segments = segment_fleet(ds, params, threads, scheduler)
    segs = [list(segments[n]) if n in segments else whole_series(x[i]) for i, n in enumerate(names)]
    rows = [(i, s) for i, ss in enumerate(segs) for s in ss if s.in_envelope]
    masked = {i: mask_faults(x[i], segs[i]) for i in {i for i, _ in rows}}
    K = max_lag_samples(params.T2, dt)
    f = frequency_grid(K, dt, params.pad_factor)
    memo, keys, found = _reused_rows(masked, rows, dt, params, cache_dir)
    cat = {k: np.empty((len(rows), *shape), dtype) for k, dtype, shape in _row_fields(f.size, K + 1)}
    for r, value in found.items():
        for k, v in zip(_FIELD_NAMES, value):
            cat[k][r] = v
    todo = [r for r in range(len(rows)) if r not in found]
    if todo:
        computed = _computed_rows(masked, rows, todo, dt, params, threads, scheduler, names, ds["time"].values)
        for k in _FIELD_NAMES:
            cat[k][todo] = computed[k]
    if memo is not None:
        for r in todo:
            memo.put(keys[r], tuple(cat[k][r] for k in _FIELD_NAMES))
    return segs, SegmentSpectrum(frequency=f, **cat)


#: The fields of a segment's estimate, in the order :func:`_row_fields` and a cache entry hold them.
_FIELD_NAMES = ("psd", "acf", "n_pairs", "prewhiten_phi", "n_valid")


def _row_fields(nf: int, nl: int) -> tuple:
    """Each field of one segment's estimate: name, dtype, shape (``nf`` frequencies, ``nl`` lags)."""
    return tuple(zip(_FIELD_NAMES, (float, float, np.int64, float, np.int64), ((nf,), (nl,), (nl,), (), ())))


def _psd_row(samples: np.ndarray, dt: float, settings: tuple) -> tuple:
    """Return one segment's Eq. 11-13 estimate as the fields of :func:`_row_fields`.

    ``settings`` is ``(T1, T2, estimator, pad_factor)``. What a cache entry of segment spectra holds:
    :func:`fleet_segment_psds` computes its rows in vectorised chunks (equal to this to rounding) and keys each
    as this function of the segment's samples.
    """
    T1, T2, estimator, pad = settings
    p = segment_psds(samples[None, :], dt, T1, T2, estimator=estimator, pad_factor=pad, workers=1)
    return p.psd[0], p.acf[0], p.n_pairs[0], float(p.prewhiten_phi[0]), int(p.n_valid[0])


def _reused_rows(masked, rows, dt: float, params: SpectralParams, cache_dir: str | None):
    """Return the cache of segment spectra, each row's key, and the rows found in it (row -> its fields)."""
    if not cache_dir or not rows:
        return None, [], {}
    from tropobound.cache import Memo

    memo = Memo(_psd_row, cache_dir)  # keyed on this module's source and what it imports (spectral.psd)
    if not memo.usable:
        return None, [], {}
    settings = (params.T1, params.T2, params.estimator, params.pad_factor)
    keys = [memo.key(masked[i][s.start : s.stop], dt, settings) for i, s in rows]
    found = {}
    for r, k in enumerate(keys):
        hit, value = memo.get(k)
        if hit:
            found[r] = value
    return memo, keys, found


def _computed_rows(masked, rows, todo, dt, params, threads, scheduler, names, times) -> dict[str, np.ndarray]:
    """Eq. 11-13 for the rows ``todo``, in vectorised chunks of similar length (:func:`fleet_segment_psds`).

    Each field of :func:`_row_fields`, one row per item of ``todo``, in its order.
    """
    sub = [rows[r] for r in todo]
    # at most ROWS_PER_TASK segments per vectorised call: the padded FFTs of a call are its memory
    # (segments of similar length together, so little of a call is padding)
    n_tasks = max(int(threads), -(-len(sub) // ROWS_PER_TASK), 1)
    by_length = np.argsort([s.stop - s.start for _, s in sub], kind="stable")
    chunks = [c for c in np.array_split(by_length, n_tasks) if c.size]
    try:
        parts = fan_out(
            partial(_psd_chunk, dt=dt, params=params), _segment_rows(masked, chunks, sub), threads, scheduler
        )
    except ValueError:
        for r, (i, s) in enumerate(sub):  # name the station and segment that failed
            try:
                _psd_chunk(_segment_rows(masked, [np.array([r])], sub)[0], dt, params)
            except ValueError as exc:
                raise ValueError(f"station {names[i]}: segment [{times[s.start]}, {times[s.stop - 1]}]: {exc}") from exc
        raise
    order = np.argsort(np.concatenate(chunks))  # back to the order of ``todo``
    return {k: np.concatenate([np.atleast_1d(getattr(p, k)) for p in parts])[order] for k in _FIELD_NAMES}


def batch_spectra(
    ds: xr.Dataset,
    params: SpectralParams,
    threads: int = 1,
    segments: Mapping[str, list[Segment]] | None = None,
    scheduler: str | None = None,
    cache_dir: str | None = None,
) -> list[xr.Dataset]:
    """Per-station datasets of segment PSDs (:func:`fleet_segment_psds`, with its cache, then packaging)."""
    segs, spec = fleet_segment_psds(ds, params, threads, segments, scheduler, cache_dir)
    out = []
    r = 0
    nf, nl = spec.psd.shape[-1], spec.acf.shape[-1]
    for i, ss in enumerate(segs):
        keep = np.array([s.in_envelope for s in ss])
        k = int(keep.sum())
        psd = np.full((len(ss), nf), np.nan)
        acf = np.full((len(ss), nl), np.nan)
        pairs = np.zeros((len(ss), nl), np.int64)
        phi = np.full(len(ss), np.nan)
        nval = np.array([int(np.isfinite(ds["residual"].values[i, s.start : s.stop]).sum()) for s in ss])
        psd[keep], acf[keep], pairs[keep] = spec.psd[r : r + k], spec.acf[r : r + k], spec.n_pairs[r : r + k]
        phi[keep], nval[keep] = spec.prewhiten_phi[r : r + k], spec.n_valid[r : r + k]
        part = SegmentSpectrum(
            psd=psd, frequency=spec.frequency, acf=acf, n_pairs=pairs, prewhiten_phi=phi, n_valid=nval
        )
        out.append(_station_dataset(ds.isel(station=i), ss, part, params))
        r += k
    return out


def station_spectra(station: xr.Dataset, params: SpectralParams, segments: list[Segment] | None = None) -> xr.Dataset:
    """Segment PSDs of one station (see :func:`batch_spectra`)."""
    ds = station.expand_dims("station") if "station" not in station.dims else station
    name = str(ds["station"].values[0])
    return batch_spectra(ds, params, 1, None if segments is None else {name: segments})[0]


def segments_table(spectra: list[xr.Dataset]) -> pd.DataFrame:
    """One row per segment.

    Station, segment, start, end, category, n_valid, std_m, correlation time, the classification statistics, and the
    reason.
    """
    rows = []
    for ds in spectra:
        for k in range(ds.sizes["segment"]):
            rows.append(
                {
                    "station": str(ds["station"].values),
                    "segment": int(ds["segment"].values[k]),
                    "start": pd.Timestamp(ds["segment_start"].values[k]).isoformat(),
                    "end": pd.Timestamp(ds["segment_end"].values[k]).isoformat(),
                    "category": str(ds["category"].values[k]),
                    "n_valid": int(ds["n_valid"].values[k]),
                    "first_index": int(ds["first_index"].values[k]),
                    "n_samples": int(ds["n_samples"].values[k]),
                    "mean_m": float(ds["mean"].values[k]),
                    "max_abs_window_mean_m": float(ds["max_window_mean"].values[k]),
                    "std_m": float(ds["std"].values[k]),
                    "correlation_time_s": float(ds["correlation_time"].values[k]),
                    "in_envelope": bool(ds["in_envelope"].values[k]),
                    **{c: float(ds[c].values[k]) for c in STAT_COLUMNS},
                    "reason": str(ds["reason"].values[k]),
                }
            )
    return pd.DataFrame(rows)


def _envelope_members(spectra: list[xr.Dataset]) -> xr.DataArray | None:
    """Return the batch's non-fault segment PSDs (``psd_upper`` when present) on ``member x frequency``.

    Labelled by station and segment; None when every segment is a fault. The stations must share one frequency grid.
    """
    var = "psd_upper" if "psd_upper" in spectra[0] else "psd"
    f = spectra[0]["frequency"]
    rows, stations, segments = [], [], []
    for ds in spectra:
        if not np.array_equal(ds["frequency"].values, f.values):
            raise ValueError(f"station {ds['station'].values} has another frequency grid than the batch's first")
        keep = ds["in_envelope"].values.astype(bool)
        if keep.any():
            rows.append(ds[var].values[keep])
            stations += [str(ds["station"].values)] * int(keep.sum())
            segments.append(ds["segment"].values[keep])
    if not rows:
        return None
    return xr.DataArray(
        np.concatenate(rows),
        dims=("member", "frequency"),
        coords={"frequency": f, "station": ("member", stations), "segment": ("member", np.concatenate(segments))},
        attrs=spectra[0][var].attrs,
        name=var,
    )


def batch_envelope(spectra: list[xr.Dataset]) -> xr.Dataset:
    """Envelope over the non-fault segments of a batch of stations (of ``psd_upper`` when present).

    A batch whose segments are all faults gives an envelope of ``-inf``
    (station ``""``, segment -1), which any other batch overrides in
    :func:`fleet_envelope`.
    """
    members = _envelope_members(spectra)
    if members is not None:
        out = envelope(members)
    else:
        f = spectra[0]["frequency"].values
        out = envelope(
            xr.DataArray(
                np.full((1, f.size), -np.inf),
                dims=("member", "frequency"),
                coords={"frequency": f, "station": ("member", [""]), "segment": ("member", [-1])},
                attrs={"units": "m2 Hz-1"},
            ),
            allow_empty=True,
        )
    if members is not None and "psd_upper" in spectra[0]:  # the paper's envelope too, to price the confidence limits
        est = [ds["psd"].values[ds["in_envelope"].values.astype(bool)] for ds in spectra]
        out["estimate_envelope"] = (
            "frequency",
            np.concatenate([e for e in est if e.size]).max(axis=0),
            {"units": "m2 Hz-1", "long_name": "max envelope of the segments' Eq. 13 estimates (Eq. 19, the paper's)"},
        )
    out.attrs.update({k: spectra[0].attrs[k] for k in ("sample_interval_s", "window_T1_s", "window_T2_s", "estimator")})
    out.attrs["psd_convention"] = PSD_CONVENTION
    return out.merge(unstable_envelope(spectra))


def unstable_envelope(spectra: list[xr.Dataset]) -> xr.Dataset:
    """Envelope of the unstable segments' periodogram upper limits, per bin (``-inf``: no unstable segment there).

    ``unstable_envelope`` (m2/Hz) on ``unstable_frequency``, with
    ``unstable_envelope_station`` and ``unstable_envelope_segment`` (``""``
    and -1 where none).
    """
    fu = spectra[0]["unstable_frequency"].values
    best = np.full(fu.size, -np.inf)
    station = np.full(fu.size, "", dtype=object)
    segment = np.full(fu.size, -1, np.int32)
    for ds in spectra:
        p = ds["unstable_psd_upper"].values
        if not np.isfinite(p).any():
            continue
        p = np.where(np.isfinite(p), p, -np.inf)
        k = np.argmax(p, axis=0)
        v = p[k, np.arange(fu.size)]
        take = v > best
        best[take] = v[take]
        station[take] = str(ds["station"].values)
        segment[take] = ds["segment"].values[k[take]]
    return xr.Dataset(
        {
            "unstable_envelope": (
                "unstable_frequency",
                best,
                {"units": "m2 Hz-1", "long_name": "max of the unstable segments' periodogram upper limits"},
            ),
            "unstable_envelope_station": ("unstable_frequency", station.astype(str), {"long_name": "station"}),
            "unstable_envelope_segment": ("unstable_frequency", segment, {"long_name": "segment"}),
        },
        coords={"unstable_frequency": ("unstable_frequency", fu, UNSTABLE_FREQUENCY_ATTRS)},
    )
