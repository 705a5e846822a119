"""The seed paper's published figures, in one place, for the experiments to compare with.

Every experiment that prints "the paper's number beside ours" imports it from
here; none of these values is used to compute anything.

Tables hold ``(emax µm, erms µm, eaver %)`` triples (Eq. 19 of the paper).

Examples
--------
>>> TABLE3[5.0]["PID"][1]  # PID erms at 5 rad/s, µm
0.3764
>>> sorted(TABLE3[50.0]) == sorted(TABLE3_METHODS)
True
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

__all__ = [
    "DATASHEET",
    "FEASIBILITY",
    "FIG13",
    "SINE_OMEGAS_RAD_S",
    "TABLE2",
    "TABLE3",
    "TABLE3_METHODS",
    "TABLE4",
    "pid_erms_um",
]

Row = tuple[float, float, float]

#: The angular frequencies of the sine tests ``30 + 30 sin(w t)`` µm (Table 3), rad/s.
SINE_OMEGAS_RAD_S: tuple[float, ...] = (5.0, 15.0, 30.0, 50.0)

#: Table 3's methods, best first as in the paper.
TABLE3_METHODS: tuple[str, ...] = ("Closed-LSTM", "Open-LSTM", "PI-PISMC", "PID")

#: Table 2: modelling error of the three feature sets (emax µm, erms µm, eaver %).
TABLE2: Mapping[str, Row] = MappingProxyType(
    {"pos": (0.3596, 0.078, 0.25), "pos+vel": (0.2557, 0.0565, 0.18), "pos+vel+acc": (0.245, 0.0568, 0.18)}
)

#: Table 3 as printed: per method, its row at each of :data:`SINE_OMEGAS_RAD_S` in turn.
_TABLE3_ROWS: Mapping[str, tuple[Row, ...]] = {
    "Closed-LSTM": ((0.1190, 0.0389, 0.14), (0.1233, 0.0458, 0.14), (0.1505, 0.0795, 0.26), (0.2226, 0.1255, 0.42)),
    "Open-LSTM": ((0.2599, 0.0599, 0.18), (0.4066, 0.1766, 0.58), (0.8143, 0.3983, 1.39), (1.4239, 0.7599, 2.69)),
    "PI-PISMC": ((0.2130, 0.0631, 0.19), (0.6680, 0.2911, 0.94), (1.5483, 0.7765, 2.49), (2.2705, 1.3307, 4.04)),
    "PID": ((0.5664, 0.3764, 1.22), (1.6362, 1.1255, 3.62), (3.3138, 2.2575, 7.34), (5.6024, 3.7567, 12.17)),
}

#: Table 3: tracking of the sines, by w (rad/s) and method (emax µm, erms µm, eaver %).
TABLE3: Mapping[float, Mapping[str, Row]] = MappingProxyType(
    {
        w: MappingProxyType({method: rows[k] for method, rows in _TABLE3_ROWS.items()})
        for k, w in enumerate(SINE_OMEGAS_RAD_S)
    }
)

#: Table 4: one random NURBS trajectory (emax µm, erms µm, eaver %); its ILC is the RBF-ILC.
TABLE4: Mapping[str, Row] = MappingProxyType(
    {"Closed-LSTM": (0.1582, 0.0539, 0.0220), "RBF-ILC": (0.0947, 0.0303, 0.0110), "PID": (2.8396, 0.8045, 2.7900)}
)

#: Sec. 4.4 / Fig. 13: modelling error of the three networks (εmax µm, εrms µm).
FIG13: Mapping[str, tuple[float, float]] = MappingProxyType(
    {"narx": (0.35, 0.071), "gru": (0.60, 0.093), "lstm": (0.24, 0.057)}
)

#: The closed-loop checks of Sec. 4.2: disturbance recovery time of Fig. 9 (s), the
#: variance (µm²) and repetition error (µm) of the repeatability test of Fig. 10.
FEASIBILITY: Mapping[str, float] = MappingProxyType(
    {"recovery_s": 0.030, "variance_um2": 3e-3, "repetition_error_um": 0.3}
)

#: The actuator's datasheet (Table 1): step response time (s) and stroke (µm).
DATASHEET: Mapping[str, float] = MappingProxyType({"step_response_s": 0.015, "stroke_um": 60.0})


def pid_erms_um() -> dict[float, float]:
    """Table 3's PID erms by w (rad/s), µm: what plain PI tracking of the sines gives."""
    return {w: rows["PID"][1] for w, rows in TABLE3.items()}
