"""The gallery: every picture of docs/gallery.md drawn by today's code, and the page itself.

Each picture is either a command's own picture (``surfwbn sample --png``, ``surfwbn view
--screenshot``, ...), run as a user runs it in a work folder holding ``bunny.obj`` (the
Stanford bunny of the shared meshes) and ``spot.obj`` (the bundled mesh), or panes drawn
here from the same public functions, side by side. The page names the commands that drew
each picture and the figures measured on the samples in the same run. Pictures are scaled
to at most :data:`WIDTH` pixels wide and written as optimised PNG under ``docs/gallery/``.

    python benchmarks/gallery.py [--meshes DIR] [--out docs] [--only NAME ...]

``make gallery`` runs it (the peers come with the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import _common
import numpy as np
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]
#: The widest picture, in pixels.
WIDTH = 1000
#: Samples on each mesh in the peers' comparison (few enough to see each sample's colour)
#: and in the viewer's side by side.
N = 3000


@dataclass
class Picture:
    """One picture of the page: its file, heading, caption and the commands that drew it."""

    name: str
    heading: str
    caption: str
    commands: list[str]


class Work:
    """The work folder: the commands run in it, as a user would type them."""

    def __init__(self, folder: Path, pictures: Path) -> None:
        self.folder = folder
        self.pictures = pictures

    def run(self, command: str) -> None:
        words = shlex.split(command)
        if words[0] == "surfwbn":
            words = [sys.executable, "-m", "surfwbn", *words[1:]]
        elif words[0] == "python":
            words = [sys.executable, *words[1:]]
        done = subprocess.run(words, cwd=self.folder, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"`{command}` failed:\n{done.stderr[-2000:]}")

    def keep(self, produced: str, name: str) -> None:
        """Scale a picture the work folder holds and put it in the gallery as ``name``."""
        shrink(self.folder / produced, self.pictures / name)


def shrink(source: Path, target: Path) -> None:
    """Write ``source`` as an optimised PNG of 256 colours at most :data:`WIDTH` pixels wide
    (the shaded pictures look the same at less than half the bytes)."""
    from PIL import Image

    image = Image.open(source).convert("RGB")
    if image.width > WIDTH:
        image = image.resize((WIDTH, round(image.height * WIDTH / image.width)), Image.LANCZOS)
    image = image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    image.save(target, format="PNG", optimize=True)


def save_figure(figure, path: Path) -> None:
    import matplotlib.pyplot as plt

    figure.savefig(path, dpi=100, facecolor="white")
    plt.close(figure)


# --- panes drawn here ------------------------------------------------------------------------


def pane(
    view: str,
    size: tuple[int, int],
    *,
    mesh: tuple[np.ndarray, np.ndarray] | None = None,
    points: np.ndarray | None = None,
    rgb: np.ndarray | None = None,
    radius: float | None = None,
    dots: np.ndarray | None = None,
) -> np.ndarray:
    """One off-screen picture, (height, width, 3) uint8: a shaded mesh, spheres, dots.

    ``points`` are drawn as spheres of ``radius`` in the colours ``rgb`` ((n, 3) in [0, 1]),
    ``dots`` (a raw cloud) as small dark points; the camera is the named view fitted to all.
    """
    import pyvista

    from surfwbn.render import place_camera, quiet_vtk, sample_radius, sphere_mesh, view_camera
    from surfwbn.render.palette import SURFACE_COLOUR

    quiet_vtk()
    plotter = pyvista.Plotter(off_screen=True, window_size=list(size))
    try:
        plotter.set_background("white")
        seen = []
        if mesh is not None:
            vertices, faces = mesh
            cells = np.column_stack([np.full(len(faces), 3), faces]).ravel()
            surface = pyvista.PolyData(vertices, cells)
            plotter.add_mesh(surface, color=SURFACE_COLOUR, smooth_shading=True, specular=0.1, ambient=0.15)
            seen.append(vertices)
        if points is not None:
            radius = sample_radius(points) if radius is None else radius
            colours = np.round(255 * np.asarray(rgb)).astype(np.uint8)
            detail = 2 if len(points) <= 10000 else 1
            spheres = sphere_mesh(
                points, np.full(len(points), radius), {"colour": colours}, subdivisions=detail
            )
            plotter.add_mesh(
                spheres, scalars="colour", rgb=True, smooth_shading=True, specular=0.2, ambient=0.3
            )
            seen.append(points)
        if dots is not None:
            plotter.add_points(dots, color=(0.25, 0.25, 0.25), point_size=2.0, lighting=False)
            seen.append(dots)
        seen = np.vstack(seen)
        place_camera(plotter, view_camera(view, seen.min(axis=0), seen.max(axis=0)), seen)
        plotter.enable_anti_aliasing("ssaa")
        return np.asarray(plotter.screenshot(return_img=True))[..., :3].copy()
    finally:
        plotter.close()


def panes_figure(
    path: Path, images: list[np.ndarray], titles: list[str], colour_bar: str | None = None
) -> None:
    """The images side by side, each with its title, and a captured-area colour bar below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from surfwbn_viewer.window import CAPACITY_CMAP, CAPACITY_RANGE

    height, width = images[0].shape[:2]
    bar = 0.6 if colour_bar else 0.0
    figure = plt.figure(figsize=(len(images) * width / 100, height / 100 + 0.7 + bar))
    top = 1 - 0.7 / figure.get_figheight()
    low = bar / figure.get_figheight()
    for index, (image, title) in enumerate(zip(images, titles, strict=True)):
        axes = figure.add_axes((index / len(images), low, 1 / len(images), top - low))
        axes.imshow(image)
        axes.set_axis_off()
        axes.set_title(title, fontsize=11, loc="center")
    if colour_bar:
        axes = figure.add_axes((0.3, 0.35 * low, 0.4, 0.25 * low))
        scale = matplotlib.cm.ScalarMappable(matplotlib.colors.Normalize(*CAPACITY_RANGE), CAPACITY_CMAP)
        figure.colorbar(scale, cax=axes, orientation="horizontal")
        axes.set_title(colour_bar, fontsize=10)
        axes.tick_params(labelsize=9)
    save_figure(figure, path)


# --- the pictures --------------------------------------------------------------------------------


def _pcu_near(surface, n: int) -> np.ndarray:
    # point-cloud-utils' count is approximate (7182 for 5000 asked on the bunny): the request
    # scaled until it gives n within 1 %
    import run_all

    asked = n
    for _ in range(6):
        points = run_all._peer("pcu", surface, asked)
        if abs(len(points) - n) <= 0.01 * n:
            break
        asked = max(1, round(asked * n / len(points)))
    return points


def _capacity(points: np.ndarray, surface) -> np.ndarray:
    from surfwbn.analysis import captured_areas
    from surfwbn.mesh.surface import refine

    pieces = refine(surface, np.sqrt(surface.area / (150 * len(points))))
    captured = captured_areas(points, pieces.centroids, pieces.areas)
    return captured / captured.mean()


def _capacity_rgb(capacity: np.ndarray) -> np.ndarray:
    import matplotlib
    from surfwbn_viewer.window import CAPACITY_CMAP, CAPACITY_RANGE

    low, high = CAPACITY_RANGE
    return matplotlib.colormaps[CAPACITY_CMAP]((capacity - low) / (high - low))[:, :3]


def _normals_under(points: np.ndarray, surface) -> np.ndarray:
    # the normals of the faces under the points (the peers return positions only)
    from surfwbn.mesh.projection import build_projector, project
    from surfwbn.mesh.surface import refine

    pieces = refine(surface, np.sqrt(surface.area / (8 * len(points))))
    return surface.face_normals[project(build_projector(surface, pieces), points).face_index]


def _stats(points: np.ndarray, surface, capacity: np.ndarray) -> dict:
    from surfwbn.analysis import spacing_stats

    spacing = spacing_stats(points, surface.area)
    return {"delta_min": spacing.delta_min, "delta_avg": spacing.delta_avg, "cv": float(capacity.std())}


def peers(work: Work) -> list[Picture]:
    """surfwbn next to Open3D's and point-cloud-utils' Poisson disk on two meshes, by captured area."""
    import run_all

    import surfwbn
    from surfwbn.exchange import load_surface, save_samples

    pictures = []
    for mesh, view in (("bunny", "auto"), ("spot", "auto")):
        surface = load_surface(work.folder / f"{mesh}.obj")
        sets = {"surfwbn": surfwbn.sample(surface, N, seed=0).points}
        sets["Open3D"] = run_all._peer("open3d", surface, N)
        sets["point-cloud-utils"] = _pcu_near(surface, N)
        images, titles, rows = [], [], []
        for method, points in sets.items():
            capacity = _capacity(points, surface)
            stats = _stats(points, surface, capacity)
            rgb = _capacity_rgb(capacity)
            radius = 0.4 * float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))
            images.append(
                pane(
                    view,
                    (640, 560),
                    mesh=(surface.vertices, surface.faces),
                    points=points,
                    rgb=rgb,
                    radius=radius,
                )
            )
            titles.append(
                f"{method}: {len(points)} samples\nδ_min {stats['delta_min']:.2f}, δ_avg "
                f"{stats['delta_avg']:.3f}, captured-area cv {stats['cv']:.3f}"
            )
            rows.append((method, len(points), stats))
            if mesh == "bunny":  # for the spectra
                stem = {"surfwbn": "surfwbn", "Open3D": "open3d", "point-cloud-utils": "pcu"}[method]
                save_samples(work.folder / f"{stem}.xyz", points, _normals_under(points, surface))
        panes_figure(work.folder / "peers.png", images, titles, colour_bar="captured area / mean area")
        work.keep("peers.png", f"peers_{mesh}.png")
        summary = "; ".join(
            f"{method} δ_avg {stats['delta_avg']:.3f} and cv {stats['cv']:.3f}" for method, _, stats in rows
        )
        pictures.append(
            Picture(
                f"peers_{mesh}.png",
                f"Against Poisson disk: {'the Stanford bunny' if mesh == 'bunny' else 'spot'}",
                f"{N} samples on {mesh}.obj by surfwbn (defaults, seed 0), by Open3D's "
                "`sample_points_poisson_disk` and by point-cloud-utils' `sample_mesh_poisson_disk` "
                "(whose count is approximate: asked again until it is within 1 %), "
                "each sample coloured by the area it captures (its nearest-sample region of a fine "
                "refinement) over the mean: the even teal of surfwbn's is blue noise that also "
                f"shares the area out evenly. Measured: {summary}.",
                [f"python benchmarks/gallery.py --only peers   # {mesh}.obj, n = {N}"],
            )
        )
    return pictures


def spectra(work: Work) -> list[Picture]:
    """The bunny's three sample sets of :func:`peers`, analysed side by side."""
    command = "surfwbn analyze surfwbn.xyz open3d.xyz pcu.xyz --mesh bunny.obj --plot spectra.png -q"
    if not (work.folder / "surfwbn.xyz").is_file():
        peers(work)
    work.run(command)
    work.keep("spectra.png", "spectra_bunny.png")
    return [
        Picture(
            "spectra_bunny.png",
            "Spectra side by side",
            "The differential domain analysis (Wei and Wang 2011) of the three sets above on the "
            "bunny: the spectrum of each (top), its radial mean and anisotropy. surfwbn's has the "
            "dark disc of low frequencies and the sharp ring of blue noise; the Poisson-disk sets' "
            "rings are weaker.",
            ["python benchmarks/gallery.py --only peers   # writes the three .xyz files", command],
        )
    ]


def two_classes(work: Work) -> list[Picture]:
    from surfwbn.exchange import load_samples

    command = "surfwbn sample bunny.obj -n 2000,2000 --seed 0 -o two.npz --png bunny_two_classes.png"
    work.run(command)
    work.keep("bunny_two_classes.png", "bunny_two_classes.png")
    settings = load_samples(work.folder / "two.npz").settings
    return [
        Picture(
            "bunny_two_classes.png",
            "Two classes",
            "Two classes of 2,000 samples on the bunny, coloured by class: each class is blue "
            f"noise and so is their union (weights (1, 1, 2)/4); {settings['iterations']} "
            f"iterations at ε = {settings['eps']:g}.",
            [command],
        )
    ]


def adaptive(work: Work) -> list[Picture]:
    from surfwbn.exchange import load_surface

    surface = load_surface(work.folder / "spot.obj")
    height = surface.vertices[:, 1]
    density = 0.1 + ((height - height.min()) / np.ptp(height)) ** 2
    np.save(work.folder / "height.npy", density)
    command = "surfwbn sample spot.obj -n 5000 --density height.npy -o adaptive.ply --png adaptive.png"
    work.run(command)
    work.keep("adaptive.png", "adaptive_spot.png")
    return [
        Picture(
            "adaptive_spot.png",
            "An adaptive density",
            "5,000 samples on spot following a density that grows with the square of the height, "
            "from 0.1 at the hooves to 1.1 at the horns (one value per vertex, `height.npy`): the "
            "spacing follows the density, evenly at each level.",
            [
                "python -c \"import numpy as np, trimesh; y = trimesh.load('spot.obj').vertices[:, 1]; "
                "np.save('height.npy', 0.1 + ((y - y.min()) / np.ptp(y)) ** 2)\"",
                command,
            ],
        )
    ]


def _spacing(points: np.ndarray) -> float:
    return float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))


def uneven_cloud(work: Work) -> list[Picture]:
    from surfwbn.exchange import load_samples, load_surface
    from surfwbn.render import CLASS_COLOURS

    scan = (
        "python -m surfwbn_data_gen.scans bunny.obj -n 30000 --density-ratio 10 --density step -o uneven.ply"
    )
    command = "surfwbn sample uneven.ply -n 3000 -o uneven_samples.ply"
    work.run(scan)
    work.run(command)
    cloud = load_surface(work.folder / "uneven.ply")
    truth = load_surface(work.folder / "uneven_truth.ply")
    samples = load_samples(work.folder / "uneven_samples.ply").points
    mesh = (truth.vertices, truth.faces)
    grey = np.full((cloud.size, 3), 0.2)
    blue = np.tile(CLASS_COLOURS[0] / 255, (len(samples), 1))
    images = [
        pane(
            "auto", (560, 520), mesh=mesh, points=cloud.points, rgb=grey, radius=0.5 * _spacing(cloud.points)
        ),
        pane("auto", (560, 520), mesh=mesh, points=samples, rgb=blue, radius=0.3 * _spacing(samples)),
    ]
    panes_figure(
        work.folder / "uneven.png",
        images,
        [f"the scan: {cloud.size} points, ten times denser on one side", f"surfwbn: {len(samples)} samples"],
    )
    work.keep("uneven.png", "uneven_cloud.png")
    return [
        Picture(
            "uneven_cloud.png",
            "A raw uneven cloud and its samples",
            "A scan of the bunny ten times denser on one side of a plane than on the other (left, "
            "its points) and 3,000 samples of the scan (right), both drawn on the scan's true mesh "
            "(`uneven_truth.ply`, which the scan generator writes beside it): the samples follow "
            "the surface's area, not the scan's density.",
            [scan, command],
        )
    ]


def reconstruction(work: Work) -> list[Picture]:
    import run_all  # noqa: F401  (the peers' module; keeps the import path the same)
    from bench_reconstruct import _open3d_pipeline

    from surfwbn.exchange import load_surface

    scan = "python -m surfwbn_data_gen.scans bunny.obj -n 40000 --noise 0.005 -o scan.ply"
    command = "surfwbn reconstruct scan.ply -n 4000 -o mesh.ply --png mesh.png --view side"
    work.run(scan)
    start = time.perf_counter()
    work.run(command)
    ours_seconds = time.perf_counter() - start
    cloud = load_surface(work.folder / "scan.ply")
    start = time.perf_counter()
    vertices, faces, _ = _open3d_pipeline(cloud.points, 8)
    open3d_seconds = time.perf_counter() - start
    ours = load_surface(work.folder / "mesh.ply")
    images = [
        pane(
            "side",
            (520, 560),
            points=cloud.points,
            rgb=np.full((cloud.size, 3), 0.55),
            radius=0.6 * _spacing(cloud.points),
        ),
        pane("side", (520, 560), mesh=(vertices, faces)),
        pane("side", (520, 560), mesh=(ours.vertices, ours.faces)),
    ]
    panes_figure(
        work.folder / "reconstruction.png",
        images,
        [
            f"the scan: {cloud.size} points, noise 0.5 %",
            "Open3D's Poisson on the scan",
            "surfwbn reconstruct, 4000 samples",
        ],
    )
    work.keep("reconstruction.png", "reconstruction_bunny.png")
    return [
        Picture(
            "reconstruction_bunny.png",
            "A noisy scan and its reconstruction",
            "A scan of the bunny with Gaussian noise of 0.5 % of its diagonal (left), Open3D's "
            "screened Poisson reconstruction of it as its documentation gives it (normals from 30 "
            "neighbours, depth 8, the lowest 1 % of the density cut; middle) and `surfwbn "
            "reconstruct` through 4,000 blue-noise samples (right), seen from the side. The "
            f"command took {ours_seconds / open3d_seconds:.1f} times Open3D's time in this run; "
            "`benchmarks/results/bench_reconstruct.md` has the distances to the true mesh.",
            [scan, command],
        )
    ]


def stipple(work: Work) -> list[Picture]:
    import matplotlib

    photo = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    shutil.copyfile(photo, work.folder / "grace_hopper.jpg")
    command = "surfwbn stipple grace_hopper.jpg -n 12000 --model cmyk -o hopper.svg --png hopper.png"
    work.run(command)
    work.keep("hopper.png", "stipple_hopper.png")
    return [
        Picture(
            "stipple_hopper.png",
            "Stippling",
            "Colour stippling of Grace Hopper's portrait (matplotlib's sample image, public "
            "domain) with 12,000 dots of one size: a class of dots per ink of the CMYK model, "
            "each class and the union blue noise (the paper's Fig. 16).",
            [command],
        )
    ]


def viewer(work: Work) -> list[Picture]:
    command = (
        f"surfwbn view bunny.obj -n {N} --side-by-side --capacity --screenshot viewer.png "
        "--window-size 1200x760 -q"
    )
    work.run(command)
    work.keep("viewer.png", "viewer_side_by_side.png")
    return [
        Picture(
            "viewer_side_by_side.png",
            "The viewer, side by side",
            f"`surfwbn view` off screen: {N} surfwbn samples next to Open3D's Poisson disk at the "
            "same n, coloured by captured area, with each set's statistics.",
            [command],
        )
    ]


DRAWINGS: dict[str, Callable[[Work], list[Picture]]] = {
    "peers": peers,
    "spectra": spectra,
    "two_classes": two_classes,
    "adaptive": adaptive,
    "uneven_cloud": uneven_cloud,
    "reconstruction": reconstruction,
    "stipple": stipple,
    "viewer": viewer,
}


def page(pictures: list[Picture]) -> str:
    """The Markdown of docs/gallery.md."""
    lines = [
        "# Gallery",
        "",
        "Every picture here is drawn by `make gallery` (`benchmarks/gallery.py`) from the code of",
        "this version, in a folder holding `bunny.obj` (the Stanford bunny) and `spot.obj` (the",
        "bundled mesh); below each, the commands that drew it, and the figures measured in that",
        f"run. Pictures are scaled to {WIDTH} pixels wide.",
        "",
    ]
    for picture in pictures:
        lines += [
            f"## {picture.heading}",
            "",
            f"![{picture.heading}](gallery/{picture.name})",
            "",
            picture.caption,
            "",
            "```sh",
            *picture.commands,
            "```",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=_common.shared_meshes_dir())
    parser.add_argument("--out", type=Path, default=ROOT / "docs", help="docs folder (default: docs/)")
    parser.add_argument(
        "--only", nargs="+", choices=list(DRAWINGS), help="draw only these (the page is kept)"
    )
    args = parser.parse_args(argv)
    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    if bunny is None:
        print("gallery: the Stanford bunny of the shared meshes is needed (--meshes DIR)", file=sys.stderr)
        return 1
    from surfwbn.exchange import bundled_mesh_path

    pictures_folder = args.out / "gallery"
    pictures_folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="surfwbn-gallery-") as folder:
        work = Work(Path(folder), pictures_folder)
        shutil.copyfile(bunny, work.folder / "bunny.obj")
        shutil.copyfile(bundled_mesh_path(), work.folder / "spot.obj")
        pictures = []
        for name in args.only or DRAWINGS:
            start = time.perf_counter()
            pictures += DRAWINGS[name](work)
            print(f"{name}: {time.perf_counter() - start:.0f} s", flush=True)
    if not args.only:
        (args.out / "gallery.md").write_text(page(pictures), encoding="utf-8")
    for picture in pictures:
        size = (pictures_folder / picture.name).stat().st_size
        print(f"{picture.name}: {size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
