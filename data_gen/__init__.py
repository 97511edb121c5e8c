"""Seeded synthetic test data with ground truth: meshes, noisy scans, images, scatters.

Each module is a small command line (``python -m data_gen.<module> --help``) over plain
functions that take a ``seed``; the same seed always writes byte-identical files. The
package installs as ``surfwbn_data_gen`` (``python -m surfwbn_data_gen.meshes``); no module
names the package, so the same code runs under both names.
"""
