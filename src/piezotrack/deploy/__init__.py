"""Deployment: the streaming compensator, generated C, ONNX export, latency, real rigs.

* :class:`~piezotrack.deploy.streaming.StreamingCompensator` — the offline
  algorithm one loop cycle at a time (``reset`` / ``step``), with a fixed
  preview of :func:`~piezotrack.deploy.streaming.preview_samples` loop samples;
* :func:`~piezotrack.deploy.c_export.export_c` — the same as one C99 ``.h`` and ``.c``;
* :func:`~piezotrack.deploy.onnx_export.export_onnx` — one network step as ONNX;
* :func:`~piezotrack.deploy.bench.bench` — per-step latency of all three;
* :class:`~piezotrack.deploy.rig.RigPlant` — a real rig as a plant (check it with
  :func:`piezotrack.checks.check_plant`).

See ``docs/deployment.md``.
"""

from piezotrack.deploy.bench import bench
from piezotrack.deploy.c_export import export_c, generate_c
from piezotrack.deploy.onnx_export import export_onnx
from piezotrack.deploy.rig import RigPlant
from piezotrack.deploy.streaming import StreamingCompensator, preview_samples

__all__ = ["RigPlant", "StreamingCompensator", "bench", "export_c", "export_onnx", "generate_c", "preview_samples"]
