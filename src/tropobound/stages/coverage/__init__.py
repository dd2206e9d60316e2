"""Calibrated coverage: the bound offered holds a stated probability, with a stated confidence, on units never seen.

The paper's bound (Eq. 19 on the Eq. 13 estimates, a FOGM above it) touches
its own envelope by construction; what a filter designer needs is how often
data it has *not* seen lie under it. ``bound.coverage = p`` with
``bound.confidence = c`` states that: **with confidence c for the units fitted,
a new station of the same population (or, when years are held out, a new year
of one of the fleet's stations) has a true PSD below the bound at every
frequency of the fit with probability at least p** ("true PSD": its PSD seen
through the Langel window, what its Eq. 13 estimate estimates).

It is reached in four steps:

1. Units are the fleet's stations, or its station-years when
   ``coverage.by_year`` is set and the record spans two record years
   (365.25-day spans from the first epoch; a segment belongs to the one
   holding its mid-point), or an IMU's recordings.
2. For each unit ``i`` the bound is refitted, with the run's own settings,
   to the envelope of all the other units, and its *score* is the smallest
   lift that puts the unit under it: ``s_i = max_f 10 log10(E_i(f) /
   B_{-i}(f))`` dB (negative: it lies under by that much). The envelope of
   the others is a maximum, so it differs from the fleet's only at the
   frequencies where unit ``i`` sets the fleet envelope: only those units
   need a refit, all others are scored against the fleet bound
   (:func:`leave_one_out`).
3. The scores are estimates: their spread holds the units' true differences
   and the sampling noise of their Eq. 13 estimates. The noise's share is
   measured by a parametric bootstrap of each unit's score with its
   estimates' degrees of freedom (``held_out_dof``) and taken out by variance
   matching (:func:`tropobound.tolerance.deconvolved_scores`), so that the
   *corrected* scores speak of true PSDs. Rows that are upper confidence
   limits (``psd.confidence`` > 0, the IMU) carry their noise already and are
   not corrected.
4. The lift is the corrected score that covers ``p`` with confidence ``c``:
   the ``k``-th smallest, Wilks's ``k`` (:func:`tropobound.tolerance.order_statistic_rank`)
   where the units suffice (59 for 0.95 at 0.95); beyond the order statistics,
   the upper confidence limit of the ``1 - p`` quantile of a generalized Pareto
   tail of the largest scores (:func:`tropobound.tolerance.tail_fit`), with at
   least 60 units; otherwise the largest score, with a warning naming how many
   units the level needs (an error with ``bound.coverage_strict``, and always
   from 0.99). The paper's bound is the floor: a negative lift never shrinks it.

**A lift shaped by the units' spread** (``imu.bound.lift: spread``, the IMU
default). The nested family need not be a uniform raise: with a fixed shape
``w(f)`` in ``(0, 1]`` the bound lifted by ``lambda`` is ``B(f) 10**(lambda
w(f) / 10)``, a unit's score is ``s_i = max_f 10 log10(E_i(f) / B_{-i}(f)) /
w_{-i}(f)`` (dB of lift where ``w = 1``), and the steps are unchanged (the
normalised scores of locally weighted conformal prediction: Papadopoulos et
al. 2008; Lei et al. 2018). :func:`spread_shape` takes ``w`` from how much the
units differ at each frequency, computed, like the bound, without the held-out
unit. ``w = 1`` everywhere is the uniform lift.

``coverage_reached`` is the coverage the applied lift supports with confidence
``c``: ``Beta(m, n - m + 1)``'s ``1 - c`` quantile for the ``m`` corrected
scores under it (the requested level where the tail set the lift).


The package holds three concerns: :mod:`~tropobound.stages.coverage.calibration` (the statistics),
:mod:`~tropobound.stages.coverage.units` (the held-out units from the PSD summaries) and
:mod:`~tropobound.stages.coverage.records` (the tables and the record the run writes).
"""

from tropobound.stages.coverage.calibration import (
    INTEGRITY_LEVEL,
    METHODS,
    PRICE_LEVELS,
    SPLITS,
    TAIL_CAVEAT,
    Calibration,
    FitFunction,
    HeldOutUnit,
    calibrate,
    conformal_rank,
    covered,
    leave_one_out,
    lift_at,
    spread_shape,
    tail_min_units,
)
from tropobound.stages.coverage.records import (
    coverage_record,
    coverage_table,
    price_curve,
    units_table,
)
from tropobound.stages.coverage.units import (
    RECORD_YEAR_S,
    calibrate_fleet,
    constraint_coords,
    constraint_count,
    envelopes_by,
    fleet_coverage,
    held_out_envelopes,
    offered_bound_fit,
    read_summary_variable,
    record_years,
    recording_coverage,
    unit_rows,
    unit_rows_with_dof,
)

__all__ = [
    "Calibration",
    "FitFunction",
    "HeldOutUnit",
    "INTEGRITY_LEVEL",
    "METHODS",
    "PRICE_LEVELS",
    "RECORD_YEAR_S",
    "SPLITS",
    "TAIL_CAVEAT",
    "tail_min_units",
    "calibrate",
    "calibrate_fleet",
    "conformal_rank",
    "constraint_coords",
    "constraint_count",
    "coverage_record",
    "coverage_table",
    "covered",
    "envelopes_by",
    "fleet_coverage",
    "held_out_envelopes",
    "leave_one_out",
    "lift_at",
    "offered_bound_fit",
    "price_curve",
    "read_summary_variable",
    "record_years",
    "recording_coverage",
    "spread_shape",
    "unit_rows",
    "unit_rows_with_dof",
    "units_table",
]
