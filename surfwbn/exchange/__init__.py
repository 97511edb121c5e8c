"""Files: reading surfaces, samples, densities, images and scatters; writing samples, meshes and arrays.

The only package that knows file formats, one module per family:

============================  ==============================================================
module                        formats
============================  ==============================================================
:mod:`.meshes`                meshes in: OBJ, PLY, STL, OFF, GLB (trimesh), VTK, VTP (PyVista);
                              meshes out: PLY, OBJ, OFF, STL, GLB; vertex densities (PLY, .npy)
:mod:`.pointclouds`           clouds in: PLY, OBJ, OFF, STL, GLB vertices, PCD (Open3D), XYZ
:mod:`.samples`               samples in and out: NPZ, PLY, XYZ, CSV, PCD, VTP; named arrays (NPZ)
:mod:`.images`                images in: PNG (JPEG with Pillow)
:mod:`.scatter`               labelled 2D scatters in and out: CSV
============================  ==============================================================

Each family dispatches on the extension through its table (:data:`MESH_READERS`,
:data:`POINT_READERS`, :data:`SAMPLE_READERS`, :data:`SAMPLE_WRITERS`). Every reader checks
its file first (:mod:`.paths`); every writer checks its path before any work and writes all
or nothing (:mod:`.atomic`): a temporary file beside the target, renamed into place only
when complete.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .atomic import OutputSet, atomic_write, check_destination, outputs
    from .images import read_image
    from .meshes import (
        MESH_OUTPUT_SUFFIXES,
        MESH_READERS,
        MESH_SUFFIXES,
        VTK_SUFFIXES,
        bundled_mesh_path,
        check_mesh_output_path,
        load_surface,
        load_vertex_attribute,
        load_vertex_density,
        save_mesh,
    )
    from .paths import check_suffix, readable_file
    from .pointclouds import POINT_READERS, POINT_SUFFIXES, load_point_surface
    from .samples import (
        SAMPLE_READERS,
        SAMPLE_SUFFIXES,
        SAMPLE_WRITERS,
        SampleSet,
        check_output_path,
        load_samples,
        sample_path,
        save_arrays,
        save_samples,
    )
    from .scatter import load_scatter_csv, save_scatter_csv

# every name imports its module on first use (PEP 562): the command line's parser and the
# all-or-nothing outputs load no file library
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "OutputSet": ".atomic",
        "atomic_write": ".atomic",
        "check_destination": ".atomic",
        "outputs": ".atomic",
        "read_image": ".images",
        "MESH_OUTPUT_SUFFIXES": ".meshes",
        "MESH_READERS": ".meshes",
        "MESH_SUFFIXES": ".meshes",
        "VTK_SUFFIXES": ".meshes",
        "bundled_mesh_path": ".meshes",
        "check_mesh_output_path": ".meshes",
        "load_surface": ".meshes",
        "load_vertex_attribute": ".meshes",
        "load_vertex_density": ".meshes",
        "save_mesh": ".meshes",
        "check_suffix": ".paths",
        "readable_file": ".paths",
        "POINT_READERS": ".pointclouds",
        "POINT_SUFFIXES": ".pointclouds",
        "load_point_surface": ".pointclouds",
        "SAMPLE_READERS": ".samples",
        "SAMPLE_SUFFIXES": ".samples",
        "SAMPLE_WRITERS": ".samples",
        "SampleSet": ".samples",
        "check_output_path": ".samples",
        "sample_path": ".samples",
        "load_samples": ".samples",
        "save_arrays": ".samples",
        "save_samples": ".samples",
        "load_scatter_csv": ".scatter",
        "save_scatter_csv": ".scatter",
    },
)

__all__ = [
    "OutputSet",
    "atomic_write",
    "check_destination",
    "outputs",
    "read_image",
    "MESH_OUTPUT_SUFFIXES",
    "MESH_READERS",
    "MESH_SUFFIXES",
    "VTK_SUFFIXES",
    "bundled_mesh_path",
    "check_mesh_output_path",
    "load_surface",
    "load_vertex_attribute",
    "load_vertex_density",
    "save_mesh",
    "check_suffix",
    "readable_file",
    "POINT_READERS",
    "POINT_SUFFIXES",
    "load_point_surface",
    "SAMPLE_READERS",
    "SAMPLE_SUFFIXES",
    "SAMPLE_WRITERS",
    "SampleSet",
    "check_output_path",
    "sample_path",
    "load_samples",
    "save_arrays",
    "save_samples",
    "load_scatter_csv",
    "save_scatter_csv",
]
