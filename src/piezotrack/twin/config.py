"""Configuration of the digital twin: typed, documented, validated.

Every parameter of the simulated closed-loop PEA lives here with its unit.
:func:`load_config` reads a TOML file that overrides any subset of the
defaults; an unknown key or an impossible value raises
:class:`~piezotrack.errors.ConfigError` naming the key. Every number has a
physically meaningful range (in the field's metadata, shown by :func:`show`
and checked by :func:`validate`), and :func:`validate` also refuses a
feedback loop whose linearisation is unstable
(:mod:`piezotrack.twin.stability`), naming the key that most likely caused
it and where the loop becomes stable.

The defaults reproduce the seed paper's PID tracking errors (see the
project README for the measured figures).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any

from piezotrack.errors import ConfigError, shown
from piezotrack.motion import MotionRange


def _p(default: Any, unit: str, doc: str, low: float, high: float, *, open_low: bool = False) -> Any:
    """A parameter with its unit, meaning and physically meaningful range.

    The range is [low, high], or (low, high] with ``open_low``; values outside
    it are refused by :func:`validate` naming the key and the range.
    """
    return field(default=default, metadata={"unit": unit, "doc": doc, "range": (low, high), "open_low": open_low})


# The ranges below are generous bounds on what a piezo stage, its amplifier,
# sensor and servo can physically be; they exist to refuse typos and absurd
# values (d_p = 1e30, substeps = 1e8) before the twin runs, not to tune.


@dataclass(frozen=True)
class Sampling:
    # 100 Hz .. 1 MHz: slower servos cannot hold a kHz mode, faster ones do not exist here.
    rate_hz: float = _p(10_000.0, "Hz", "controller, sensor and logging rate", 100.0, 1e6)
    # 1 .. 1000: enough for any mode below 100 kHz; more only costs time (see MAX_SUBSTEPS).
    substeps: int = _p(10, "", "RK4 substeps of the plant per controller sample", 1, 1000)


@dataclass(frozen=True)
class Amplifier:
    bandwidth_hz: float = _p(3_000.0, "Hz", "first-order lag corner of the amplifier", 1.0, 1e6)
    # +-1 kV covers every piezo amplifier (stacks run up to about 1000 V).
    v_min: float = _p(-30.0, "V", "lowest output voltage", -1000.0, 1000.0)
    v_max: float = _p(150.0, "V", "highest output voltage", -1000.0, 1000.0)
    # Off (0) in the reference twin. Piezo amplifiers deliver about 1 mA .. 10 A.
    current_max_mA: float = _p(
        0.0, "mA", "output current limit into the stack (0: unlimited); the output slews at most I_max/C", 0.0, 1e4
    )
    # Stacks and stages: about 0.01 .. 100 uF (multilayer stacks, ~1.5 uF per 10 um of stroke).
    capacitance_uF: float = _p(
        0.0, "uF", "the stack's capacitance the current limit charges (needed with current_max_mA)", 0.0, 1e3
    )


@dataclass(frozen=True)
class Hysteresis:
    # Piezo stacks and flexure stages: about 0.01 .. 2 um/V; 10 um/V is a generous cap.
    d_p: float = _p(0.511, "µm/V", "piezo gain: x_h = d_p*u - h", 0.0, 10.0, open_low=True)
    alpha: float = _p(0.28, "", "Bouc-Wen alpha (< 1)", 0.0, 1.0)
    beta: float = _p(0.0125, "1/V", "Bouc-Wen beta (must exceed |gamma|)", 0.0, 1.0)
    gamma: float = _p(0.0030, "1/V", "Bouc-Wen gamma", -1.0, 1.0)
    # Off (0) in the reference twin: rate-independent hysteresis. See components.rate_alpha.
    alpha_rate_s_per_V: float = _p(
        0.0, "s/V", "rate dependence: alpha*(1 + alpha_rate*|du/dt|), capped at 0.95 (0: rate-independent)", 0.0, 1.0
    )


@dataclass(frozen=True)
class Creep:
    a1: float = _p(0.010, "", "fast creep fraction", 0.0, 0.5)
    tau1_s: float = _p(0.10, "s", "fast creep time constant", 1e-4, 1e4)
    a2: float = _p(0.020, "", "slow creep fraction", 0.0, 0.5)
    tau2_s: float = _p(3.0, "s", "slow creep time constant", 1e-4, 1e4)


@dataclass(frozen=True)
class Mechanics:
    stiffness_N_per_um: float = _p(35.0, "N/µm", "actuator stiffness k", 1e-3, 1e4)
    resonance_hz: float = _p(2_000.0, "Hz", "first mechanical resonance", 1.0, 1e5)
    damping_ratio: float = _p(0.05, "", "damping ratio of the first mode", 0.0, 10.0)

    @property
    def mass_kg(self) -> float:
        w = 2 * math.pi * self.resonance_hz
        return self.stiffness_N_per_um * 1e6 / w**2

    @property
    def damping_Ns_per_m(self) -> float:
        return 2 * self.damping_ratio * math.sqrt(self.stiffness_N_per_um * 1e6 * self.mass_kg)


@dataclass(frozen=True)
class Friction:
    sigma0_N_per_um: float = _p(20.0, "N/µm", "LuGre bristle stiffness", 0.0, 1e4)
    sigma1_Ns_per_um: float = _p(2e-3, "N*s/µm", "LuGre bristle damping", 0.0, 1.0)
    sigma2_Ns_per_um: float = _p(2e-4, "N*s/µm", "viscous friction", 0.0, 1.0)
    fc_N: float = _p(3.0, "N", "Coulomb friction force", 0.0, 1e4, open_low=True)
    fs_N: float = _p(4.0, "N", "static (stiction) force", 0.0, 1e4, open_low=True)
    vs_um_per_s: float = _p(200.0, "µm/s", "Stribeck velocity", 1e-3, 1e6)


@dataclass(frozen=True)
class Sensor:
    noise_rms_um: float = _p(0.05, "µm", "white measurement noise, rms per sample", 0.0, 10.0)
    filter_corner_hz: float = _p(1_000.0, "Hz", "feedback low-pass corner", 0.0, 1e6, open_low=True)
    filter_gain: float = _p(1.0, "", "feedback low-pass DC gain G0", 0.1, 10.0)
    # Off (0) in the reference twin; sensor conversion plus ADC and DSP latency, whole samples.
    delay_samples: int = _p(
        0, "samples", "sensor and ADC delay: the loop reads the position this many samples late", 0, 64
    )


@dataclass(frozen=True)
class Controller:
    kind: str = field(
        default="pi", metadata={"unit": "", "doc": "feedback law: 'pi', 'pismc' (PI sliding mode) or 'open' (none)"}
    )
    # The loop must also be stable: validate() checks the linearised loop (see
    # piezotrack.twin.stability); these ranges only refuse absurd numbers.
    kp_V_per_um: float = _p(0.25, "V/µm", "proportional gain", 0.0, 100.0)
    ti_s: float = _p(0.37e-3, "s", "integral time (Ki = Kp/Ti)", 1e-6, 1e3)
    u_min: float = _p(-30.0, "V", "lowest controller output (anti-windup)", -1000.0, 1000.0)
    u_max: float = _p(150.0, "V", "highest controller output (anti-windup)", -1000.0, 1000.0)
    smc_lambda_per_s: float = _p(2_000.0, "1/s", "PISMC sliding surface s = e + lambda*int(e)", 0.0, 1e6)
    smc_gain_V: float = _p(1.0, "V", "PISMC switching gain", 0.0, 1000.0)
    smc_boundary_um: float = _p(0.5, "µm", "PISMC boundary layer width (sat(s/phi))", 1e-6, 1e3)


@dataclass(frozen=True)
class Limits:
    """The range of motion the twin accepts (:attr:`motion` gives it as one
    :class:`~piezotrack.motion.MotionRange`; the key names follow it)."""

    stroke_min_um: float = _p(-5.0, "µm", "lowest commandable reference (nominal working range 0-60 µm)", -1e4, 1e4)
    stroke_max_um: float = _p(65.0, "µm", "highest commandable reference (nominal working range 0-60 µm)", -1e4, 1e4)
    velocity_um_s: float = _p(
        5_000.0, "µm/s", "largest reference speed accepted (per sample step too)", 0.0, 1e7, open_low=True
    )
    acceleration_um_s2: float = _p(
        1e6, "µm/s^2", "largest reference acceleration (declared; the twin checks speed only)", 0.0, 1e12, open_low=True
    )

    @property
    def motion(self) -> MotionRange:
        """These limits as a :class:`~piezotrack.motion.MotionRange`.

        >>> Limits().motion
        MotionRange(stroke_um=(-5.0, 65.0), velocity_um_s=5000.0, acceleration_um_s2=1000000.0)
        """
        return MotionRange((self.stroke_min_um, self.stroke_max_um), self.velocity_um_s, self.acceleration_um_s2)


#: Keys renamed when the range-of-motion names were unified: old (section, key) -> new key.
RENAMED_KEYS = {
    ("limits", "velocity_max_um_per_s"): "velocity_um_s",
    ("limits", "acceleration_max_um_per_s2"): "acceleration_um_s2",
}


@dataclass(frozen=True)
class PlantConfig:
    """The whole twin configuration; sections mirror the signal chain."""

    sampling: Sampling = field(default_factory=Sampling)
    amplifier: Amplifier = field(default_factory=Amplifier)
    hysteresis: Hysteresis = field(default_factory=Hysteresis)
    creep: Creep = field(default_factory=Creep)
    mechanics: Mechanics = field(default_factory=Mechanics)
    friction: Friction = field(default_factory=Friction)
    sensor: Sensor = field(default_factory=Sensor)
    controller: Controller = field(default_factory=Controller)
    limits: Limits = field(default_factory=Limits)

    @property
    def dt(self) -> float:
        """Controller sample time, s."""
        return 1.0 / self.sampling.rate_hz

    def voltage_range(self) -> tuple[float, float]:
        """The lowest and highest voltage the loop can command: the controller's and the amplifier's limits.

        >>> PlantConfig().voltage_range()
        (-30.0, 150.0)
        """
        c, a = self.controller, self.amplifier
        return max(c.u_min, a.v_min), min(c.u_max, a.v_max)

    def replace(self, **sections: Any) -> PlantConfig:
        """A copy with some sections' fields replaced, validated.

        >>> PlantConfig().replace(controller={"kind": "open"}).controller.kind
        'open'
        """
        return from_dict(sections, base=self)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return dataclasses.asdict(self)


CONTROLLER_KINDS = ("pi", "pismc", "open")


def from_dict(data: dict[str, Any], base: PlantConfig | None = None, source: str = "") -> PlantConfig:
    """Override ``base`` (default: the default twin) with a nested mapping."""
    base = base or PlantConfig()
    where = f" in {source}" if source else ""
    sections = {f.name: f for f in dataclasses.fields(PlantConfig)}
    updated = {}
    for sec_name, values in data.items():
        if sec_name not in sections:
            raise ConfigError(f"unknown section [{sec_name}]{where}; known sections: {', '.join(sections)}")
        if not isinstance(values, dict):
            raise ConfigError(f"[{sec_name}]{where} must be a table of key = value pairs")
        current = getattr(base, sec_name)
        known = {f.name: f for f in dataclasses.fields(current)}
        changes = {}
        for key, value in values.items():
            if (sec_name, key) in RENAMED_KEYS:
                new = RENAMED_KEYS[sec_name, key]
                raise ConfigError(
                    f"{sec_name}.{key}{where} was renamed {sec_name}.{new} (same meaning and "
                    f"unit); write {new} = {shown(value)} in [{sec_name}] instead"
                )
            if key not in known:
                raise ConfigError(
                    f"unknown key {sec_name}.{key}{where}; known keys of [{sec_name}]: {', '.join(known)}"
                )
            default = getattr(current, key)
            changes[key] = _coerce(f"{sec_name}.{key}", value, default, where)
        updated[sec_name] = dataclasses.replace(current, **changes)
    config = dataclasses.replace(base, **updated)
    validate(config)
    return config


def _coerce(key: str, value: Any, default: Any, where: str) -> Any:
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{key}{where} must be a string, got {shown(value)}")
        return value
    if isinstance(default, int) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}{where} must be a whole number, got {shown(value)}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}{where} must be a number, got {shown(value)}")
    try:
        finite = math.isfinite(value)
    except OverflowError:  # a whole number beyond any float
        finite = False
    if not finite:
        raise ConfigError(f"{key}{where} must be finite, got {shown(value)}")
    return float(value)


#: Keys of the optional ``[preset]`` table that describes a file (not a twin parameter).
PRESET_KEYS = ("stage_class", "source")


def _read_toml(path: str | os.PathLike) -> dict[str, Any]:
    from piezotrack.io.toml_read import read_toml

    return read_toml(path, "plant file")


def _split_preset(data: dict[str, Any], path: str | os.PathLike) -> dict[str, str]:
    """Remove and check the ``[preset]`` table of ``data`` (stage class and sources, text)."""
    table = data.pop("preset", {})
    if not isinstance(table, dict):
        raise ConfigError(f"[preset] in {path} must be a table of key = value pairs")
    for key, value in table.items():
        if key not in PRESET_KEYS:
            raise ConfigError(f"unknown key preset.{key} in {path}; known keys of [preset]: {', '.join(PRESET_KEYS)}")
        if not isinstance(value, str):
            raise ConfigError(f"preset.{key} in {path} must be a string, got {shown(value)}")
    return table


def read_preset_table(path: str | os.PathLike) -> dict[str, str]:
    """The ``[preset]`` table of the TOML file at ``path`` (empty if it has none)."""
    return _split_preset(_read_toml(path), path)


def load_config(path: str | os.PathLike | None = None) -> PlantConfig:
    """The default twin, overridden by the TOML file at ``path`` if given.

    An optional ``[preset]`` table (``stage_class``, ``source``: text)
    describes the file and is not a twin parameter.
    """
    if path is None:
        return PlantConfig()
    data = _read_toml(path)
    _split_preset(data, path)
    return from_dict(data, source=str(path))


def validate(c: PlantConfig) -> None:
    """Raise :class:`ConfigError` naming the first impossible value."""

    def need(ok: bool, key: str, what: str) -> None:
        if not ok:
            raise ConfigError(f"{key}: {what}")

    positive = {
        "sampling.rate_hz": c.sampling.rate_hz,
        "amplifier.bandwidth_hz": c.amplifier.bandwidth_hz,
        "hysteresis.d_p": c.hysteresis.d_p,
        "creep.tau1_s": c.creep.tau1_s,
        "creep.tau2_s": c.creep.tau2_s,
        "mechanics.stiffness_N_per_um": c.mechanics.stiffness_N_per_um,
        "mechanics.resonance_hz": c.mechanics.resonance_hz,
        "friction.fc_N": c.friction.fc_N,
        "friction.vs_um_per_s": c.friction.vs_um_per_s,
        "sensor.filter_corner_hz": c.sensor.filter_corner_hz,
        "sensor.filter_gain": c.sensor.filter_gain,
        "controller.ti_s": c.controller.ti_s,
        "controller.smc_boundary_um": c.controller.smc_boundary_um,
        "limits.velocity_um_s": c.limits.velocity_um_s,
        "limits.acceleration_um_s2": c.limits.acceleration_um_s2,
    }
    for key, value in positive.items():
        need(value > 0, key, f"must be > 0, got {value}")
    non_negative = {
        "hysteresis.alpha": c.hysteresis.alpha,
        "creep.a1": c.creep.a1,
        "creep.a2": c.creep.a2,
        "mechanics.damping_ratio": c.mechanics.damping_ratio,
        "friction.sigma0_N_per_um": c.friction.sigma0_N_per_um,
        "friction.sigma1_Ns_per_um": c.friction.sigma1_Ns_per_um,
        "friction.sigma2_Ns_per_um": c.friction.sigma2_Ns_per_um,
        "sensor.noise_rms_um": c.sensor.noise_rms_um,
        "controller.kp_V_per_um": c.controller.kp_V_per_um,
        "controller.smc_lambda_per_s": c.controller.smc_lambda_per_s,
        "controller.smc_gain_V": c.controller.smc_gain_V,
    }
    for key, value in non_negative.items():
        need(value >= 0, key, f"must be >= 0, got {value}")
    need(c.sampling.substeps >= 1, "sampling.substeps", f"must be >= 1, got {c.sampling.substeps}")
    for sec in dataclasses.fields(c):
        section = getattr(c, sec.name)
        for f in dataclasses.fields(section):
            if "range" not in f.metadata:
                continue
            low, high = f.metadata["range"]
            value = getattr(section, f.name)
            above_low = value > low if f.metadata["open_low"] else value >= low
            if not (above_low and value <= high):
                bracket = "(" if f.metadata["open_low"] else "["
                unit = f" {f.metadata['unit']}" if f.metadata["unit"] else ""
                raise ConfigError(
                    f"{sec.name}.{f.name}: {value:g}{unit} is outside the physically meaningful "
                    f"range {bracket}{low:g}, {high:g}]{unit}; give a value in that range"
                )
    h = c.hysteresis
    need(
        h.beta > abs(h.gamma),
        "hysteresis.beta",
        f"Bouc-Wen needs beta > |gamma| for a bounded loop, got beta={h.beta}, gamma={h.gamma}",
    )
    need(h.alpha < 1, "hysteresis.alpha", f"must be < 1 (else the gain d_p*(1-alpha) vanishes), got {h.alpha}")
    need(c.creep.a1 + c.creep.a2 < 1, "creep.a1", "a1 + a2 must be < 1 so that g_inf = 1 - a1 - a2 > 0")
    need(c.friction.fs_N >= c.friction.fc_N, "friction.fs_N", "static force must be >= Coulomb force fc_N")
    need(c.amplifier.v_max > c.amplifier.v_min, "amplifier.v_max", "must exceed amplifier.v_min")
    need(
        c.amplifier.current_max_mA == 0.0 or c.amplifier.capacitance_uF > 0.0,
        "amplifier.capacitance_uF",
        f"a current limit (amplifier.current_max_mA = {c.amplifier.current_max_mA:g}) needs the "
        "stack's capacitance to set the slew rate I_max/C; give capacitance_uF > 0 or set "
        "current_max_mA = 0",
    )
    need(c.controller.u_max > c.controller.u_min, "controller.u_max", "must exceed controller.u_min")
    need(c.limits.stroke_max_um > c.limits.stroke_min_um, "limits.stroke_max_um", "must exceed stroke_min_um")
    need(
        c.controller.kind in CONTROLLER_KINDS,
        "controller.kind",
        f"must be one of {', '.join(CONTROLLER_KINDS)}, got {c.controller.kind!r}",
    )
    integration_hz = c.sampling.rate_hz * c.sampling.substeps
    fastest = max(c.mechanics.resonance_hz, c.amplifier.bandwidth_hz, c.sensor.filter_corner_hz)
    need(
        integration_hz >= 10 * fastest,
        "sampling.rate_hz",
        f"rate_hz*substeps = {integration_hz:g} Hz is too slow for the plant's fastest mode "
        f"({fastest:g} Hz); it must be at least {10 * fastest:g} Hz (raise rate_hz or substeps)",
    )
    need(
        c.sampling.rate_hz >= 2 * c.sensor.filter_corner_hz,
        "sampling.rate_hz",
        f"the loop rate must be at least twice the feedback filter corner ({2 * c.sensor.filter_corner_hz:g} Hz)",
    )
    _check_stability(c)


def _check_stability(c: PlantConfig) -> None:
    """Refuse a feedback loop whose linearisation is unstable (see :mod:`.stability`)."""
    from piezotrack.twin import stability

    radius = stability.spectral_radius(c)
    if radius < stability.STABLE_RADIUS:
        chatter = stability.switching_chatter_um(c)
        if chatter <= stability.chatter_limit_um(c):
            return
        raise ConfigError(
            f"controller.smc_gain_V: the PI sliding-mode switching law (smc_gain_V = "
            f"{c.controller.smc_gain_V:g} V over a {c.controller.smc_boundary_um:g} µm boundary layer) "
            f"makes the twin limit-cycle: in a short probe (a hold and a sine) its true position swings "
            f"{chatter:.4g} µm beyond what the PI part alone does, more than {stability.chatter_limit_um(c):.3g} µm "
            f"({stability.CHATTER_SHARE:.0%} of the stroke); {stability.diagnose_switching(c)}"
        )
    key, advice = stability.diagnose(c, PlantConfig())
    raise ConfigError(
        f"{key or 'controller'}: the linearised closed loop ({c.controller.kind} at "
        f"{c.sampling.rate_hz:g} Hz with amplifier, piezo, first mode and feedback filter) is "
        f"unstable: its largest pole has magnitude {radius:.4g}, it must be < 1, so the twin "
        f"would oscillate or diverge; {advice}"
    )


def show(config: PlantConfig) -> str:
    """The configuration as commented TOML, every key with its unit."""
    lines = ["# piezotrack twin configuration (units in comments)"]
    for sec in dataclasses.fields(config):
        section = getattr(config, sec.name)
        lines.append(f"\n[{sec.name}]")
        for f in dataclasses.fields(section):
            value = getattr(section, f.name)
            text = f'"{value}"' if isinstance(value, str) else repr(value)
            unit = f.metadata.get("unit", "")
            note = f.metadata.get("doc", "")
            if "range" in f.metadata:
                low, high = f.metadata["range"]
                note += f"; range {'(' if f.metadata['open_low'] else '['}{low:g}, {high:g}]"
            comment = f"[{unit}] {note}" if unit else note
            lines.append(f"{f.name} = {text:<12} # {comment}")
    m = config.mechanics
    lines.append(
        f"\n# derived: mass {m.mass_kg:.4g} kg, damping {m.damping_Ns_per_m:.4g} N*s/m, "
        f"Ki = Kp/Ti = {config.controller.kp_V_per_um / config.controller.ti_s:.4g} V/(µm*s)"
    )
    return "\n".join(lines) + "\n"
