import numpy as np
import pytest
import torch

from piezotrack.errors import DataError, EnvelopeError, ModelFileError
from piezotrack.learn.closed_lstm import ClosedLSTM, NotFittedError
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model_file import load_model, save_model
from piezotrack.learn.networks import build_network
from piezotrack.learn.training import TrainConfig
from piezotrack.trajectory import Trajectory
from piezotrack.twin import TwinPlant


def _erms(run, yd, skip=2000):
    return float(np.sqrt(np.mean((run["true"][skip:] - yd[skip:]) ** 2)))


def test_tiny_model_lowers_the_tracking_error(tiny_model, slow_sine):
    plant = TwinPlant()
    plant.reset(seed=3)
    desired = Trajectory(1e-4, {"desired": slow_sine})
    pid = _erms(plant.run(slow_sine), slow_sine)
    lstm = _erms(tiny_model.track(plant, desired), slow_sine)
    assert lstm < 0.6 * pid
    h = tiny_model.history_
    # the tracked best is the minimum, and training beat the untrained network on held-out data
    assert h["best_val_loss"] == min(h["val_loss"]) < h["initial_val_loss"]
    assert h["train_loss"][-1] < h["train_loss"][0]


def test_save_load_round_trip_gives_identical_output(tiny_model, slow_sine, tmp_path):
    path = tmp_path / "m.ptk"
    save_model(path, tiny_model.model_)
    loaded = load_model(path)
    np.testing.assert_array_equal(loaded.compensate(slow_sine), tiny_model.model_.compensate(slow_sine))
    assert loaded.spec == tiny_model.model_.spec and loaded.envelope == tiny_model.model_.envelope


def test_corrupt_truncated_and_foreign_files_are_refused(tiny_model, tmp_path):
    path = tmp_path / "m.ptk"
    save_model(path, tiny_model.model_)
    data = path.read_bytes()
    truncated = tmp_path / "t.ptk"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="not a piezotrack model"):
        load_model(truncated)
    flipped = bytearray(data)
    i = data.index(b"w/head.bias") + 200  # inside the weights, past the zip header
    flipped[i] ^= 0xFF
    bad = tmp_path / "b.ptk"
    bad.write_bytes(bytes(flipped))
    with pytest.raises(ModelFileError):
        load_model(bad)
    foreign = tmp_path / "f.ptk"
    with open(foreign, "wb") as handle:
        np.savez(handle, a=np.zeros(3))
    with pytest.raises(ModelFileError, match="model.json"):
        load_model(foreign)
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.ptk")


def test_wrong_rate_nan_and_out_of_envelope_desired(tiny_model, slow_sine):
    model = tiny_model.model_
    with pytest.raises(DataError, match="resample it to 10000 Hz"):
        model.compensate(slow_sine, dt=1e-3)
    bad = slow_sine.copy()
    bad[500] = np.nan
    with pytest.raises(DataError, match="sample 500"):
        model.compensate(bad)
    fast = 30 + 20 * np.sin(2 * np.pi * 40 * np.arange(5000) * 1e-4)  # 5000 um/s
    with pytest.raises(EnvelopeError, match="velocity"):
        model.compensate(fast)
    reference = model.compensate(fast, allow_extrapolation=True)  # warns, does not raise
    assert np.isfinite(reference).all()


def test_estimator_rules(twin_recordings):
    est = ClosedLSTM(network="gru", hidden=8)
    assert est.network == "gru" and not hasattr(est, "model_")
    with pytest.raises(NotFittedError):
        est.compensate(Trajectory(1e-4, {"desired": np.full(100, 30.0)}))


def test_networks_step_equals_sequence():
    for kind in ("lstm", "gru", "narx"):
        net = build_network(kind, 6, **({} if kind == "narx" else {"skip": True})).eval()
        x = torch.randn(2, 9, 6)
        full, _ = net(x)
        state = net.initial_state(2)
        steps = []
        for t in range(9):
            out, state = net.step(x[:, t], state)
            steps.append(out)
        torch.testing.assert_close(torch.stack(steps, 1), full)


def test_seeded_build_ignores_and_keeps_the_global_generator():
    torch.manual_seed(1)
    first = build_network("lstm", 6, seed=3, hidden=8)
    state = torch.random.get_rng_state()
    torch.rand(1000)  # what another model, or anything else, might have drawn meanwhile
    second = build_network("lstm", 6, seed=3, hidden=8)
    other = build_network("lstm", 6, seed=4, hidden=8)
    pairs = list(zip(first.parameters(), second.parameters(), other.parameters(), strict=True))
    assert all(torch.equal(a, b) for a, b, _ in pairs)
    assert not all(torch.equal(a, c) for a, _, c in pairs)
    torch.manual_seed(1)
    build_network("lstm", 6, seed=3, hidden=8)
    assert torch.equal(torch.random.get_rng_state(), state)


def test_same_seed_same_model_whatever_was_drawn_before(twin_recordings):
    """The training seed fixes the initial weights too, not the process's torch generator.

    Without the least-squares skip path: its float sums in MKL vary in the
    last bits from call to call, which training then amplifies.
    """

    def fit() -> list[torch.Tensor]:
        est = ClosedLSTM(
            network="lstm",
            hidden=8,
            skip=False,
            features=FeatureSpec("pos+vel", 2, 2, 10),
            train=TrainConfig(epochs=1, seq_len=60, burn_in=5, seed=3, threads=1),
        ).fit(twin_recordings[:3], progress=False)
        return [p.detach().clone() for p in est.model_.network.parameters()]

    first = fit()
    torch.rand(1000)
    second = fit()
    assert all(torch.equal(a, b) for a, b in zip(first, second, strict=True))


def test_track_keeps_the_reference_inside_a_plant_stroke_narrower_than_the_models(tiny_model, slow_sine, caplog):
    import dataclasses

    from piezotrack.twin.config import PlantConfig

    config = PlantConfig()
    config = dataclasses.replace(config, limits=dataclasses.replace(config.limits, stroke_max_um=40.0))
    plant = TwinPlant(config)
    desired = Trajectory(1e-4, {"desired": slow_sine}, name="sine to 45 µm")
    assert tiny_model.compensate(desired)["reference"].max() > 40.0  # the model's own stroke lets it pass 40
    with pytest.raises(DataError, match="outside the stroke"):
        plant.run(tiny_model.compensate(desired)["reference"])
    with caplog.at_level("WARNING", logger="piezotrack.plant"):
        run = tiny_model.track(plant, desired)
    assert run["reference"].max() <= 40.0
    assert "sine to 45 µm" in caplog.text and "[-5, 40] µm" in caplog.text


def test_track_keeps_the_reference_under_the_plants_declared_speed(tiny_model, slow_sine, caplog):
    """The model's slew limit is its training references' fastest step, which may pass a plant's
    declared speed by a fraction of a percent (slow_creep: 3005 against 3000 µm/s at a sine's start)."""
    import dataclasses

    from piezotrack.motion import derivatives
    from piezotrack.twin.config import PlantConfig

    desired = Trajectory(1e-4, {"desired": slow_sine}, name="slow sine")
    fastest = float(np.abs(derivatives(tiny_model.compensate(desired)["reference"], 1e-4)[0]).max())
    limit = 0.9 * fastest
    assert limit < tiny_model.model_.rate_limit_um_s  # the model's own slew limit lets it pass
    config = PlantConfig()
    plant = TwinPlant(dataclasses.replace(config, limits=dataclasses.replace(config.limits, velocity_um_s=limit)))
    with caplog.at_level("WARNING", logger="piezotrack.plant"):
        run = tiny_model.track(plant, desired)
    assert np.abs(derivatives(run["reference"], 1e-4)[0]).max() <= limit * (1 + 1e-9)
    assert "slow sine" in caplog.text and "slew-limited" in caplog.text
