"""Quality checks, declared once each in a registry and run by one evaluator.

Every check has an id from a closed set (the registry, :data:`CHECKS`), a section, a status
(pass / info / warn / fail / skip; ``info`` is advice that is not a defect and never changes the
verdict), the measured value, the threshold it was judged against (from the recipe's
``[checks]``, :class:`collector.model.recipe.CheckSettings`) and a one-line message. A check is a
function of the prepared input (:mod:`.subjects`) returning its results and figure data
(:class:`Outcome`); :mod:`.registry` explains how to add one.

The checks, by theme (each module's docstring lists its ids and thresholds):

- :mod:`.inputs`: ``readable``, ``compiled_contract``, ``grid_uniform``
- :mod:`.streams`: per stream ``rate``, ``jitter``, ``gaps``, ``duplicates``, ``backwards``,
  ``dropped``, ``non_finite``, ``saturation``, ``quaternion_norm``
- :mod:`.imu`: ``gravity_at_rest``, ``static_start``, ``gyro_bias``
- :mod:`.ground_truth`: ``gt_source``, ``gt_tracking_gaps``, ``gt_jumps``, ``gt_speed``,
  ``gt_path_length``
- :mod:`.sync`: ``clock_offset``, ``camera_to_imu``, ``resample_residual``,
  ``acce_calibration``, ``grv_drift``, ``world_gravity``, ``world_gyro``

Nothing here loops over samples; loops run over streams, columns or a handful of segments.
"""

# the theme modules register their checks on import (the report orders them by section)
from collector.checks import ground_truth, imu, inputs, streams, sync  # noqa: F401
from collector.checks.figures import (
    IntervalHistogram,
    Series,
    StreamSpan,
    interval_histogram,
    interval_histograms,
)
from collector.checks.measure import (
    column_ranges,
    decimate_index,
    gap_threshold,
    masked,
    plausible_rows,
)
from collector.checks.registry import (
    CHECKS,
    CheckSpec,
    Outcome,
    declare,
    evaluate,
    graded,
    make_check,
    outcome,
    skip,
    unregister,
)
from collector.checks.streams import (
    dropped_check,
    jitter_check,
    non_finite_check,
    saturation_check,
)
from collector.checks.subjects import (
    CompiledStream,
    CompiledSubject,
    RawStream,
    RecordingSubject,
)

__all__ = [
    "CHECKS",
    "CheckSpec",
    "CompiledStream",
    "CompiledSubject",
    "IntervalHistogram",
    "Outcome",
    "RawStream",
    "RecordingSubject",
    "Series",
    "StreamSpan",
    "column_ranges",
    "decimate_index",
    "declare",
    "dropped_check",
    "evaluate",
    "gap_threshold",
    "graded",
    "interval_histogram",
    "interval_histograms",
    "jitter_check",
    "make_check",
    "masked",
    "non_finite_check",
    "outcome",
    "plausible_rows",
    "saturation_check",
    "skip",
    "unregister",
]
