"""Design answers: `threshold` (dlcc.analysis.threshold_search: the smallest passing value of a
parameter) and `motor_sizing` (dlcc.analysis.motor_sizing: the motors that carry a payload),
gathered under their earlier home."""

from __future__ import annotations

from dlcc.analysis.motor_sizing import (
    MotorSizing,
    UnsaturatedRun,
    motor_paths,
    motor_sizing,
    required_factors,
    unsaturated_run,
)
from dlcc.analysis.threshold_search import (
    DEFAULT_STEPS,
    REFUSED,
    SPREADS,
    ThresholdPoint,
    ThresholdResult,
    evaluate_at,
    nominal_values,
    threshold,
)

__all__ = ["DEFAULT_STEPS", "REFUSED", "SPREADS", "MotorSizing", "ThresholdPoint",
           "ThresholdResult", "UnsaturatedRun", "evaluate_at", "motor_paths", "motor_sizing",
           "nominal_values", "required_factors", "threshold", "unsaturated_run"]
