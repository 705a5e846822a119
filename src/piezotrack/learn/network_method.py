"""What the two network methods share: the network's shape, training on recordings, loading.

Closed-LSTM (:mod:`piezotrack.learn.closed_lstm`) and Open-LSTM
(:mod:`piezotrack.baselines.open_lstm`) learn the same kind of network from
the same features of a measured position; they differ in the target (the
closed loop's ``reference`` or the open loop's ``voltage``) and in what they
command. :class:`NetworkMethod` holds the common part.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from piezotrack.estimator import Estimator
from piezotrack.learn.features import FeatureSpec
from piezotrack.learn.model import InverseModel
from piezotrack.learn.networks import InverseNet, build_network, network_hyper
from piezotrack.learn.training import TrainConfig, recording_kind, train_network, training_pairs
from piezotrack.trajectory import Trajectory

__all__ = ["NetworkMethod", "network_shape"]


def network_shape(net: InverseNet) -> dict[str, Any]:
    """The constructor arguments (hidden, layers, dropout, skip) a trained network was built with.

    NARX (and the linear inverse, a NARX network without hidden layers) keeps its defaults: an empty dict.
    """
    if net.kind == "narx":
        return {}
    return {"hidden": net.hidden, "layers": net.layers, "dropout": float(net.drop.p), "skip": net.skip is not None}


class NetworkMethod(Estimator):
    """Base of the network methods; subclasses store ``network``, ``hidden``, ``layers``, ``dropout``, ``skip``."""

    network: str
    hidden: int
    layers: int
    dropout: float
    skip: bool

    #: Both run on any feedback law (the method contract's ``needs_feedback``).
    needs_feedback = None
    #: A network small enough to fit in seconds (the method contract's ``tiny_params``); Open-LSTM adds
    #: its own recordings' settings.
    tiny_params: dict = {
        "hidden": 8,
        "layers": 1,
        "features.past": 2,
        "features.future": 2,
        "train.epochs": 1,
        "train.seq_len": 40,
        "train.burn_in": 5,
        "train.batch_size": 8,
        "train.seed": 0,
        "train.threads": 1,
    }

    def network_hyper(self) -> dict[str, Any]:
        """The :func:`~piezotrack.learn.networks.build_network` arguments of these settings."""
        return network_hyper(self.network, hidden=self.hidden, layers=self.layers, dropout=self.dropout, skip=self.skip)

    def _train(
        self,
        recordings: Sequence[Trajectory],
        spec: FeatureSpec,
        filter_hz: float | None,
        train: TrainConfig,
        *,
        target_signal: str,
        progress: bool,
        leave_out: Sequence | None = None,
    ) -> tuple[InverseNet, dict]:
        """Build this method's network and fit it to ``target_signal`` from the recordings'
        ``actual``, leaving out the samples ``leave_out`` marks
        (:func:`~piezotrack.learn.training.training_pairs`)."""
        pairs = training_pairs(recordings, spec, filter_hz, target_signal=target_signal, leave_out=leave_out)
        kinds = [recording_kind(r[target_signal]) for r in recordings]
        return self._fit_pairs(pairs, kinds, recordings, spec, train, progress=progress)

    def _fit_pairs(
        self,
        pairs,
        kinds: Sequence[str],
        recordings: Sequence[Trajectory],
        spec: FeatureSpec,
        train: TrainConfig,
        *,
        progress: bool,
        network: str | None = None,
    ) -> tuple[InverseNet, dict]:
        """Build the network (``network``, default this method's) and fit it on ready training pairs;
        ``kinds`` (one per recording) steers the validation split."""
        kind = network or self.network
        hyper = (
            self.network_hyper()
            if network is None
            else network_hyper(kind, hidden=self.hidden, layers=self.layers, dropout=self.dropout, skip=self.skip)
        )
        net = build_network(kind, spec.n_inputs, seed=train.seed, **hyper)
        history = train_network(net, pairs, train, progress=progress, kinds=kinds)
        history["val_names"] = [recordings[i].name or f"#{i}" for i in history.get("val_trajectories", [])]
        return net.cpu().eval(), history

    def _adopt(self, model: InverseModel, history: dict | None = None) -> None:
        """Take a trained (or loaded) model as this method's learned state.

        ``history`` is the full training history of a fit (with the per-epoch
        wall times the model file leaves out); a loaded model has the file's.
        """
        self.model_ = model
        self.history_ = model.meta.get("history", {}) if history is None else history
