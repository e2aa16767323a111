"""rtamt, the independent STL oracle of the window and trigger assessments' tests."""
from __future__ import annotations

import numpy as np
import rtamt


def rtamt_robustness(spec_text: str, t: np.ndarray, env: dict[str, np.ndarray], dt_ms: int) -> np.ndarray:
    """rtamt's discrete-time offline robustness of ``spec_text`` over the trace, one value per
    sample (rtamt's bounds are in whole sampling periods, given here in milliseconds)."""
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in env:
        spec.declare_var(name, "float")
    spec.spec = spec_text
    spec.set_sampling_period(dt_ms, "ms", 0.1)
    spec.parse()
    out = spec.evaluate({"time": t.tolist(), **{k: v.tolist() for k, v in env.items()}})
    assert len(out) == t.size             # one robustness value per sample, the end included
    return np.array([v for _, v in out], dtype=np.float64)
