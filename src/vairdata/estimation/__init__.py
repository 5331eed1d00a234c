"""vairdata.estimation: zero-wind, basic VAD, advanced-VAD EKF and RTS smoother.

Public API (imported lazily)::

    estimate(flight, forecast, vehicle, method="ekf"|"smoother"|"basic"|"zero-wind", config=None)
    evaluate(estimate, truth, t_start=15.0) -> dict
    FilterConfig   # settings, TOML-readable
    StreamingVad   # the streaming filter, one call per sample
"""

from __future__ import annotations

from typing import Any

__all__ = ["FilterConfig", "StreamingVad", "estimate", "evaluate"]


def __getattr__(name: str) -> Any:
    if name == "estimate":
        from vairdata.estimation.api import estimate

        return estimate
    if name == "evaluate":
        from vairdata.estimation.metrics import evaluate

        return evaluate
    if name == "FilterConfig":
        from vairdata.estimation.config import FilterConfig

        return FilterConfig
    if name == "StreamingVad":
        from vairdata.estimation.streaming import StreamingVad

        return StreamingVad
    raise AttributeError(name)
