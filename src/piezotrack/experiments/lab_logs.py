"""Servo logs as a lab writes them, made from twin runs: the stand-ins for real users' files.

A position servo's software logs at its own rate (often 100 Hz to a few
kHz), headerless, in ms and mm, with columns nobody asked for, the position
quantised by its encoder. :func:`logged_run` plays a reference held at the
log rate on the twin (whose loop runs at its own rate) and samples what a
logger would see; :func:`write_servo_log` writes it in such a layout, and
:data:`SERVO_LOG_READ` are the read options that take it back. A current
limit on the amplifier (:func:`saturating_config`) makes the loop run at a
speed limit after large steps, as the first real servo the project met did.

:func:`open_loop_lab_recording` is an open-loop stack as a lab saves it: at
rest for 3.3 s, a −87 V step that rings, then a 1 Hz ±150 V sine, written by
:func:`write_open_loop_lab_file` headerless with ``;``, decimal commas and the
time in ms (read back with :data:`OPEN_LOOP_LAB_READ`).

Examples
--------
>>> square_wave(1.0, 0.0, 10.0, 2.0, 4).tolist()
[0.0, 0.0, 10.0, 10.0, 0.0, 0.0, 10.0, 10.0]
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from piezotrack.errors import ConfigError
from piezotrack.io.layout import ReadOptions
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant
from piezotrack.twin.config import PlantConfig

__all__ = [
    "OPEN_LOOP_LAB_READ",
    "OPEN_LOOP_RATE_HZ",
    "SERVO_LOG_COLUMNS",
    "SERVO_LOG_READ",
    "logged_run",
    "open_loop_lab_recording",
    "saturating_config",
    "sine_sweep",
    "square_wave",
    "write_open_loop_lab_file",
    "write_servo_log",
]

#: The columns of :func:`write_servo_log`'s files, as ``--columns`` names them.
SERVO_LOG_COLUMNS = ("time_ms", "target", "reference_mm", "actual_mm", "speed", "current")

#: Read options for those files (``--columns ... --ignore target,speed,current --delimiter tab``).
SERVO_LOG_READ = ReadOptions(columns=SERVO_LOG_COLUMNS, ignore=("target", "speed", "current"), delimiter="\t")


def square_wave(period_s: float, lo: float, hi: float, duration_s: float, rate_hz: float) -> np.ndarray:
    """A square wave between ``lo`` and ``hi`` (µm), ``lo`` first, sampled at ``rate_hz``."""
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    return np.where((t % period_s) < period_s / 2, float(lo), float(hi))


def sine_sweep(f0_hz: float, f1_hz: float, lo: float, hi: float, duration_s: float, rate_hz: float) -> np.ndarray:
    """A linear chirp from ``f0_hz`` to ``f1_hz`` between ``lo`` and ``hi`` (µm), starting at rest at ``lo``."""
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    phase = 2 * np.pi * (f0_hz * t + (f1_hz - f0_hz) * t**2 / (2 * duration_s))
    return (lo + hi) / 2 - (hi - lo) / 2 * np.cos(phase)


def saturating_config(
    current_max_mA: float = 2.0, capacitance_uF: float = 1.0, base: PlantConfig | None = None
) -> PlantConfig:
    """``base`` (the reference twin) with an amplifier current limit: the stack's voltage slews at
    most I/C (2 mA into 1 µF: 2000 V/s, about 1000 µm/s of travel)."""
    config = base or PlantConfig()
    return dataclasses.replace(
        config,
        amplifier=dataclasses.replace(config.amplifier, current_max_mA=current_max_mA, capacitance_uF=capacitance_uF),
    )


def logged_run(
    plant: TwinPlant,
    reference_log: np.ndarray,
    log_hz: float,
    *,
    seed: int = 0,
    quantum_um: float | None = None,
    name: str = "",
) -> Trajectory:
    """The twin's closed loop given ``reference_log`` (µm, at ``log_hz``), as a logger at ``log_hz`` sees it.

    Each reference sample is held for the twin's loop samples of one log
    step; the actual position is taken at the end of each hold, rounded to
    ``quantum_um`` when given. The plant is reset with ``seed`` first.
    """
    loop_hz = 1.0 / plant.dt
    hold = loop_hz / log_hz
    if abs(hold - round(hold)) > 1e-6 or hold < 1:
        raise ConfigError(f"the log rate {log_hz:g} Hz must divide the twin's loop rate {loop_hz:g} Hz")
    hold = int(round(hold))
    reference_log = np.asarray(reference_log, float)
    plant.reset(seed=seed)
    run = plant.run(np.repeat(reference_log, hold), check_speed=False)
    actual = run["actual"][hold - 1 :: hold]
    if quantum_um:
        actual = np.round(actual / quantum_um) * quantum_um
    return Trajectory(1.0 / log_hz, {"reference": reference_log, "actual": actual}, name=name)


def write_servo_log(path: str | os.PathLike, rec: Trajectory, target: np.ndarray | None = None) -> None:
    """Write ``rec`` as a servo's export: headerless, tab-separated, ms and mm, columns :data:`SERVO_LOG_COLUMNS`.

    ``target`` is the path planner's target (the reference itself when None);
    speed (mm/s) is the actual position's, current is zero.
    """
    target = rec["reference"] if target is None else np.asarray(target, float)
    speed = np.gradient(rec["actual"], rec.dt) if rec.n > 1 else np.zeros(rec.n)
    rows = np.column_stack(
        [rec.time * 1e3, target / 1e3, rec["reference"] / 1e3, rec["actual"] / 1e3, speed / 1e3, np.zeros(rec.n)]
    )
    np.savetxt(path, rows, delimiter="\t", fmt=["%.3f", "%.6f", "%.6f", "%.5f", "%.3f", "%.2f"])


#: The open-loop lab recording's rate, Hz.
OPEN_LOOP_RATE_HZ = 5000.0

#: Read options of :func:`write_open_loop_lab_file`'s files, as command-line flags.
OPEN_LOOP_LAB_READ = ("--time-unit", "ms", "--delimiter", ";", "--decimal", ",")


def open_loop_lab_recording(seed: int = 1, duration_s: float = 10.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, applied voltage V, measured displacement µm) of a bipolar open-loop twin at 5 kHz.

    Rest until 3.3 s, a −87 V step held 0.12 s (the stack's 300 Hz mode rings
    for tens of ms after it), then a 1 Hz ±150 V sine continuing from −87 V.
    """
    config = TwinPlant().config.replace(
        controller={"kind": "open", "u_min": -150.0, "u_max": 150.0},
        amplifier={"v_min": -150.0, "v_max": 150.0},
        sampling={"rate_hz": OPEN_LOOP_RATE_HZ},
        mechanics={"resonance_hz": 300.0, "damping_ratio": 0.03},
        limits={"stroke_min_um": -80.0, "stroke_max_um": 80.0},
    )
    twin = TwinPlant(config)
    twin.reset(seed=seed)
    n = int(round(duration_s * OPEN_LOOP_RATE_HZ))
    t = np.arange(n) / OPEN_LOOP_RATE_HZ
    u = np.zeros(n)
    i0, i1 = int(round(3.3 * OPEN_LOOP_RATE_HZ)), int(round(3.42 * OPEN_LOOP_RATE_HZ))
    u[i0:i1] = -87.0
    u[i1:] = 150.0 * np.sin(2 * np.pi * (t[i1:] - t[i1]) + np.arcsin(-87.0 / 150.0))
    run = twin.run(np.zeros(n), feedforward_V=u)
    return t, run["voltage"], run["actual"]


def write_open_loop_lab_file(path: str | os.PathLike, t: np.ndarray, *columns: np.ndarray) -> None:
    """Rows of time (ms) and ``columns``, headerless, ``;``-separated, with decimal commas and 4 decimals."""
    with open(path, "w") as f:
        for row in zip(np.asarray(t) * 1e3, *columns, strict=True):
            f.write(";".join(f"{x:.4f}".replace(".", ",") for x in row) + "\n")
