"""Spectra and spacing statistics against values derived from their definitions.

Derived values used below (how they follow from the published definitions):

- Hexagonal lattice with N points on unit area: nearest-neighbour distance d_hex, so
  delta_min = delta_avg = 1; its Delaunay links are regular hexagons, whose sides turn by
  60 degrees, so every e^{6 i phi} is the same and Q6 = 1; the largest empty circle is the
  circumcircle of its triangles, radius d_hex / sqrt(3) = 0.577 d_hex.
- Its PSA radial power follows from g(r) being a sum of rings at the lattice distances
  r_s with m_s points each: P(nu) = |1 + sum_s m_s w(r_s) J0(2 pi nu r_s) - N W(nu)|,
  W the 2D transform of the Blackman window (Heck et al. 2013, Eq. 6 with g written
  out). Evaluating nu_eff and Omega on that closed form for N = 780 gives 0.965 and 9.66.
- Uniform random points: E g = 1, so E P = 1 and C(nu) = 1 > 0.1 everywhere: nu_eff = 0.
  P - 1 = (2 / (N - 1)) sum_pairs w J0 - N W is a degenerate U-statistic with variance
  2 int w^2 J0^2 dA, so Omega = 10 sqrt(area mean of that variance over [0, 5 sqrt N]),
  0.245 for N = 1024.
- Dart throwing has no closed form: its nu_eff and Omega are derived by evaluating the
  same definitions on the exact periodogram's radial mean averaged over several sets.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import j0

import surfwbn
from surfwbn.analysis import (
    RadialPower,
    blackman,
    boundary_distance,
    coverage_radius,
    dart_throwing,
    differential_spectrum,
    effective_nyquist,
    hex_lattice,
    hex_spacing,
    jittered_grid,
    make_domain,
    orientational_order,
    oscillation,
    periodogram,
    plane_spectrum,
    radial_distribution_torus,
    radial_power,
    random_on_surface,
    random_square,
    relative_radius,
    ring_statistics,
    spacing_stats,
)
from surfwbn.analysis.plane_spectrum import _psa_window_radius
from surfwbn.mesh.surface import make_surface, unit_square


def _window_transforms(nu, radii, steps=5000, reach=0.25):
    r = (np.arange(steps) + 0.5) * reach / steps
    return np.array(
        [
            2 * np.pi * np.sum(blackman(r, R) * j0(2 * np.pi * f * r) * r) * reach / steps
            for f, R in zip(nu, radii, strict=True)
        ]
    )


def _psa_grid(n):
    root = np.sqrt(n)
    nu = np.arange(int(8 * root / (root / 200)) + 1) * (root / 200)
    return nu, _psa_window_radius(nu, n)


@pytest.fixture(scope="module")
def lattice():
    return hex_lattice(26, 30)


def test_hex_lattice_spacing_order_and_coverage(lattice):
    stats = spacing_stats(lattice, 1.0)
    assert stats.delta_min == pytest.approx(1.0, abs=2e-3)
    assert stats.delta_avg == pytest.approx(1.0, abs=2e-3)
    assert relative_radius(lattice, 1.0) == pytest.approx(stats.delta_min)
    assert orientational_order(lattice, periodic=True) > 0.999
    grid = (np.stack(np.meshgrid(np.arange(400), np.arange(400)), -1).reshape(-1, 2) + 0.5) / 400
    interior = np.all((grid > 0.1) & (grid < 0.9), axis=1)
    assert coverage_radius(lattice, 1.0, grid[interior]) == pytest.approx(1 / np.sqrt(3), abs=0.01)


def test_hex_lattice_radial_power_matches_its_lattice_sum(lattice):
    n = len(lattice)
    measured = radial_power(radial_distribution_torus(lattice))
    # independent: the ideal lattice's shells, no point set, no binning
    d = hex_spacing(1.0, n)
    a, b = np.meshgrid(np.arange(-40, 41), np.arange(-40, 41))
    shell = np.hypot((a + 0.5 * b).ravel(), (b * np.sqrt(3) / 2).ravel()) * d
    shell = shell[(shell > 0) & (shell < 0.25)]
    nu, radii = _psa_grid(n)
    lattice_sum = np.array(
        [np.sum(blackman(shell, R) * j0(2 * np.pi * f * shell)) for f, R in zip(nu, radii, strict=True)]
    )
    expected = np.abs(1 + lattice_sum - n * _window_transforms(nu, radii))
    low = nu <= 3 * np.sqrt(n)
    assert np.allclose(measured.power[low], expected[low], atol=0.05 + 0.03 * expected[low])
    derived = RadialPower(nu / np.sqrt(n), expected, n)
    assert effective_nyquist(derived) == pytest.approx(0.965, abs=0.006)
    assert effective_nyquist(measured) == pytest.approx(effective_nyquist(derived), abs=0.006)
    assert oscillation(measured) == pytest.approx(oscillation(derived), rel=0.02)
    assert oscillation(derived) == pytest.approx(9.66, abs=0.05)


def test_random_points_are_flat_with_derived_nu_eff_and_omega():
    n = 1024
    nu, radii = _psa_grid(n)
    r = (np.arange(5000) + 0.5) * 0.25 / 5000
    variance = np.array(
        [
            2 * np.sum(blackman(r, R) ** 2 * j0(2 * np.pi * f * r) ** 2 * 2 * np.pi * r) * 0.25 / 5000
            for f, R in zip(nu, radii, strict=True)
        ]
    )
    top = nu <= 5 * np.sqrt(n)
    x, y = nu[top], variance[top] * nu[top]
    derived = 10 * np.sqrt(2 * np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)) / x[-1] ** 2)
    assert derived == pytest.approx(0.245, abs=0.005)
    omegas = []
    for seed in range(2):
        points = random_square(n, seed=seed)
        s = plane_spectrum(points)
        assert s.effective_nyquist == 0.0
        band = (s.radial.frequency > 0.5) & (s.radial.frequency < 3)
        assert abs(np.median(s.radial.power[band]) - 1) < 0.05
        rings = (s.periodogram_frequency > 0.5) & (s.periodogram_frequency < 2)
        assert abs(np.mean(s.periodogram_mean[rings]) - 1) < 0.1
        assert abs(np.nanmean(s.anisotropy_db[rings])) < 1.0  # 0 dB: exponential periodogram values
        assert spacing_stats(points, 1.0).delta_min < 0.1
        omegas.append(s.oscillation)
    assert np.mean(omegas) == pytest.approx(derived, rel=0.25)


def test_dart_throwing_agrees_with_its_periodogram_and_keeps_its_radius():
    n = 512
    radius = 0.75 * hex_spacing(1.0, n)
    sets = [dart_throwing(n, radius, seed=seed) for seed in range(3)]
    assert all(len(s) == n for s in sets)
    assert min(spacing_stats(s, 1.0).delta_min for s in sets) >= 0.75
    hankel = [plane_spectrum(s, image_frequency=0.5) for s in sets]
    grams = [periodogram(s, max_frequency=6.0) for s in sets]
    k = grams[0].wavenumbers
    kx, ky = np.meshgrid(k, k)
    rad = np.hypot(kx, ky)
    power = np.mean([g.power for g in grams], axis=0)
    centres, mean, _ = ring_statistics(power[rad > 0], rad[rad > 0], 1.0, count=int(k[-1]))
    ok = np.isfinite(mean)
    derived = RadialPower(np.r_[0.0, centres[ok] / np.sqrt(n)], np.r_[mean[ok][0], mean[ok]], n)
    nu_eff = np.mean([h.effective_nyquist for h in hankel])
    omega = np.mean([h.oscillation for h in hankel])
    assert 0.4 < effective_nyquist(derived) < 0.8
    assert nu_eff == pytest.approx(effective_nyquist(derived), abs=0.05)
    assert omega == pytest.approx(oscillation(derived), rel=0.15)


def test_jittered_grid_keeps_its_radius():
    side, jitter = 32, 0.5
    points = jittered_grid(side, jitter=jitter, seed=0)
    r = (1 - jitter) / side
    assert spacing_stats(points, 1.0).delta_min >= r / hex_spacing(1.0, side * side)


def test_periodogram_is_the_direct_sum():
    points = random_square(40, seed=3)
    gram = periodogram(points, max_frequency=1.0)
    k = gram.wavenumbers
    for ky, kx in ((0, 1), (3, -2), (-5, 4)):
        direct = np.abs(np.exp(-2j * np.pi * (points @ np.array([kx, ky]))).sum()) ** 2 / 40
        assert gram.power[np.flatnonzero(k == ky)[0], np.flatnonzero(k == kx)[0]] == pytest.approx(direct)


def test_plane_statistics_under_symmetries_of_the_torus():
    points = dart_throwing(400, 0.7 * hex_spacing(1.0, 400), seed=5)
    base = plane_spectrum(points)
    moved = np.mod(np.column_stack([1 - points[:, 1], points[:, 0]]) + [0.3, 0.55], 1.0)  # 90 degrees, shift
    other = plane_spectrum(moved)
    assert other.effective_nyquist == pytest.approx(base.effective_nyquist)
    assert other.oscillation == pytest.approx(base.oscillation, rel=1e-6)
    assert orientational_order(moved, periodic=True) == pytest.approx(
        orientational_order(points, periodic=True)
    )


def test_orientational_order_on_tangent_patches_matches_planar_delaunay():
    points = random_square(1500, seed=2)
    flat = np.column_stack([points, np.zeros(len(points))])
    up = np.tile([0.0, 0.0, 1.0], (len(points), 1))
    assert orientational_order(flat, up) == pytest.approx(orientational_order(points), abs=0.01)
    assert 0.3 < orientational_order(points) < 0.42


@pytest.fixture(scope="module")
def sphere():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3)
    return make_surface(mesh.vertices, mesh.faces)


def test_dda_on_a_sphere_hole_and_ring_for_blue_noise_flat_for_random(sphere):
    n = 600
    domain = make_domain(sphere, n)
    blue = surfwbn.sample(sphere, n, seed=0, max_iter=40)
    dda = differential_spectrum(blue.points, blue.normals, sphere.area, reference=domain.reference)
    low = (dda.frequency > 0.05) & (dda.frequency < 0.5)
    assert dda.radial_power[low].mean() < 0.15
    peak = int(np.argmax(dda.radial_power))
    assert 0.85 < dda.frequency[peak] < 1.25 and dda.radial_power[peak] > 1.5
    points, face = random_on_surface(sphere, n, seed=1)
    white = differential_spectrum(points, sphere.face_normals[face], sphere.area, reference=domain.reference)
    band = white.frequency > 0.05
    assert abs(white.radial_power[band].mean() - 1) < 0.1
    assert np.abs(white.radial_power[band] - 1).max() < 0.45


def test_dda_of_a_flat_mesh_matches_the_2d_spectrum():
    n = 2048
    d_hex = hex_spacing(1.0, n)
    points = dart_throwing(n, 0.75 * d_hex, seed=0)
    flat = np.column_stack([points, np.zeros(n)])
    domain = make_domain(unit_square(), n, square=True)
    anchors = boundary_distance(domain, flat) > 6 * d_hex
    dda = differential_spectrum(
        flat, np.tile([0.0, 0.0, 1.0], (n, 1)), 1.0, anchors=anchors, reference=domain.reference
    )
    torus = radial_power(radial_distribution_torus(points), window_radius=6 * d_hex, max_frequency=2.5)
    assert np.abs(np.interp(dda.frequency, torus.frequency, torus.power) - dda.radial_power).max() < 0.06
    # the image's ring means agree with the radial curve (FFT path against Hankel path)
    along = np.interp(dda.ring_frequency, dda.frequency, dda.radial_power)
    assert np.nanmax(np.abs(along - dda.image_mean)) < 0.05


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_surface_statistics_invariant_under_rotation_and_scale(sphere):
    from surfwbn.analysis import analyze_points

    n = 400
    points, _ = random_on_surface(sphere, n, seed=4)
    base = analyze_points(points, make_domain(sphere, n))
    rotation, scale = _rotation(7), 3.7
    moved_surface = make_surface(sphere.vertices @ rotation.T * scale, sphere.faces)
    moved = analyze_points(points @ rotation.T * scale, make_domain(moved_surface, n))
    for key in ("delta_min", "delta_avg", "relative_radius", "q6", "capacity_cv", "coverage_radius"):
        assert moved.summary()[key] == pytest.approx(base.summary()[key], rel=1e-6, abs=1e-9), key
    assert np.abs(moved.dda.radial_power - base.dda.radial_power).max() < 0.03


def test_adaptive_dda_rescales_by_density():
    def ramp(p):
        return 0.2 + p[:, 0]

    n = 1000
    blue = surfwbn.sample(unit_square(), n, density=ramp, seed=0, max_iter=40)
    domain = make_domain(unit_square(), n, square=True)
    up = np.tile([0.0, 0.0, 1.0], (n, 1))
    reach = 6 * hex_spacing(1.0, n) / np.sqrt(0.2 / 0.7)
    anchors = boundary_distance(domain, blue.points) > min(reach, 0.3)
    adaptive = differential_spectrum(blue.points, up, 1.0, density=ramp(blue.points), anchors=anchors)
    uniform = differential_spectrum(blue.points, up, 1.0, anchors=anchors)
    low = (adaptive.frequency > 0.1) & (adaptive.frequency < 0.5)
    assert adaptive.radial_power[low].mean() < 0.25
    # without the rescaling, the rings of the sparse and dense parts smear into a lower peak
    assert adaptive.radial_power.max() > uniform.radial_power.max() + 0.15
    # random samples of the same density, rescaled the same way, are white
    rng = np.random.default_rng(3)
    candidates = rng.random((8 * n, 2))
    keep = rng.random(8 * n) < ramp(candidates) / 1.2
    white = np.column_stack([candidates[keep][:n], np.zeros(n)])
    anchors = boundary_distance(domain, white) > min(reach, 0.3)
    flat = differential_spectrum(white, up, 1.0, density=ramp(white), anchors=anchors)
    assert abs(flat.radial_power[flat.frequency > 0.1].mean() - 1) < 0.15


def test_planar_spacing_and_order_invariant_under_rotation_and_scale():
    points = dart_throwing(500, 0.7 * hex_spacing(1.0, 500), seed=8)
    angle, scale = 0.7, 2.5
    turn = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = points @ turn.T * scale + [4.0, -1.0]
    base, other = spacing_stats(points, 1.0), spacing_stats(moved, scale**2)
    assert other.delta_min == pytest.approx(base.delta_min)
    assert other.delta_avg == pytest.approx(base.delta_avg)
    assert orientational_order(moved) == pytest.approx(orientational_order(points))


def test_hex_lattice_on_tangent_patches_has_order_one(lattice):
    flat = np.column_stack([lattice, np.zeros(len(lattice))])
    up = np.tile([0.0, 0.0, 1.0], (len(lattice), 1))
    interior = np.all((lattice > 0.15) & (lattice < 0.85), axis=1)
    assert orientational_order(flat, up, mask=interior) > 0.999
    assert orientational_order(lattice, mask=interior) > 0.999


@pytest.mark.slow
def test_dda_on_the_bunny_hole_and_ring_for_blue_noise_flat_for_random(bunny):
    from surfwbn.analysis import analyze_points

    n = 3000
    domain = make_domain(bunny, n)
    blue = analyze_points(surfwbn.sample(bunny, n, seed=0).points, domain).dda
    low = (blue.frequency > 0.05) & (blue.frequency < 0.5)
    assert blue.radial_power[low].mean() < 0.1
    peak = int(np.argmax(blue.radial_power))
    assert 0.9 < blue.frequency[peak] < 1.2 and blue.radial_power[peak] > 1.8
    points, _ = random_on_surface(bunny, n, seed=1)
    white = analyze_points(points, domain).dda
    assert abs(white.radial_power[white.frequency > 0.05].mean() - 1) < 0.1
