"""Sampling many meshes with the same settings on a Dask cluster, resumable through a manifest.

A batch is a list of mesh and point-cloud files (named one by one, as folders searched at
every depth or as glob patterns; other files are left out), one output folder and one set of
:class:`BatchSettings`. Each shape is one Dask task, :func:`sample_shape`, which reads the
mesh, samples it with :func:`surfwbn.sample` and sends the samples and their spacing
statistics back; this process writes each output atomically (temporary file, then rename)
and appends one line per shape to ``manifest.jsonl`` in the output folder:

``input`` (absolute path), ``sha256`` (of the input's bytes), ``density_file`` and
``density_sha256`` (the shape's density file and the hash of its bytes, with a ``{stem}``
density pattern), ``output`` (relative to the folder), ``status`` (``done`` or ``failed``),
``error``, ``settings``, ``seconds`` and ``cpu_seconds`` (on the worker), ``finished`` (UTC
time), ``points``, ``quality`` (δ_min, δ_avg, percentiles, iterations, energy),
``normalization`` (centre and scale, with ``unit-sphere``), ``worker``, and ``output_bytes``
and ``output_sha256`` of the written output. A shape that fails (a bad mesh, a missing
density file or vertex property, a memory refusal, an output that cannot be written) is
recorded ``failed`` and the batch goes on. A target density (:attr:`BatchSettings.density`)
is one rule for every shape: vertex properties of each PLY mesh, or a ``.npy`` file per mesh
named by a pattern with ``{stem}``.

A rerun reads the manifest and skips every shape whose output has the size and SHA-256 its
record gives (a truncated output is sampled again) and whose record has the same hashes of
the input and of its density file (the settings must be those of the earlier run, or the
run is refused); a shape that failed is skipped too unless ``retry_failed``. The manifest
keeps one line per shape: it is compacted when a batch opens the folder and when it ends,
and a line torn by a killed run is dropped. The workers read the meshes and density files
by path, so on a cluster of several machines they must be on a filesystem the machines
share; only this process writes.

Modules: ``settings`` (:class:`BatchSettings`, :data:`BATCH_CONFIG`), ``manifest`` (the
shapes, the manifest and the plan), ``worker`` (the task of one shape), ``lock`` (the output
folder), ``client`` (the Dask cluster), ``run`` (the run loop, :func:`sample_batch`).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .client import dask_client
    from .lock import check_output_folder, output_folder
    from .manifest import (
        MANIFEST_NAME,
        BatchInputs,
        BatchPlan,
        ShapeTask,
        check_settings,
        file_sha256,
        find_inputs,
        find_shapes,
        open_manifest,
        plan_batch,
        read_manifest,
        write_manifest,
    )
    from .run import BatchSummary, run_batch, sample_batch
    from .settings import BATCH_CONFIG, FORMATS, NORMALIZATIONS, BatchSettings
    from .worker import ShapeSamples, normalize_unit_sphere, sample_shape

# Imported on first use (PEP 562): the command line reads BATCH_CONFIG without loading Dask.
_MODULES = {
    ".client": ("dask_client",),
    ".lock": ("check_output_folder", "output_folder"),
    ".manifest": (
        "MANIFEST_NAME",
        "BatchInputs",
        "BatchPlan",
        "ShapeTask",
        "check_settings",
        "file_sha256",
        "find_inputs",
        "find_shapes",
        "open_manifest",
        "plan_batch",
        "read_manifest",
        "write_manifest",
    ),
    ".run": ("BatchSummary", "run_batch", "sample_batch"),
    ".settings": ("BATCH_CONFIG", "FORMATS", "NORMALIZATIONS", "BatchSettings"),
    ".worker": ("ShapeSamples", "normalize_unit_sphere", "sample_shape"),
}
__getattr__, __dir__ = lazy_exports(
    __name__, {name: module for module, names in _MODULES.items() for name in names}
)

__all__ = [
    "MANIFEST_NAME",
    "FORMATS",
    "NORMALIZATIONS",
    "BATCH_CONFIG",
    "BatchSettings",
    "ShapeTask",
    "ShapeSamples",
    "BatchPlan",
    "BatchSummary",
    "BatchInputs",
    "find_inputs",
    "find_shapes",
    "file_sha256",
    "read_manifest",
    "write_manifest",
    "open_manifest",
    "check_settings",
    "plan_batch",
    "normalize_unit_sphere",
    "sample_shape",
    "check_output_folder",
    "output_folder",
    "dask_client",
    "run_batch",
    "sample_batch",
]
