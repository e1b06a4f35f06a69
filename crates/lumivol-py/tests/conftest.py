"""Shared fixtures: small volumes with known structure, and the CLI binary to compare with."""

import os
import pathlib
import shutil

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]


def cli_path():
    """The `lumivol` binary: $LUMIVOL_CLI, else the workspace's build (release, then the test
    profile's, which `cargo test --workspace` builds), else PATH."""
    if os.environ.get("LUMIVOL_CLI"):
        return os.environ["LUMIVOL_CLI"]
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for p in (target / "release" / "lumivol", target / "debug" / "lumivol"):
        if p.exists():
            return str(p)
    return shutil.which("lumivol")


@pytest.fixture(scope="session")
def cli():
    p = cli_path()
    if p is None:
        if os.environ.get("CI"):
            pytest.fail("no lumivol binary (run cargo test --workspace or cargo build -p lumivol-cli first)")
        pytest.skip("SKIPPED: no lumivol binary (set LUMIVOL_CLI)")
    return p


def blobs(shape=(20, 24, 28), dtype=np.int16):
    """A volume indexed [z, y, x] that is different along every axis: two ellipsoids of
    different values off centre, plus a ramp along x, so a transposed or flipped reading
    renders differently."""
    z, y, x = np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij")
    nz, ny, nx = shape
    a = 200.0 * (((x - 0.3 * nx) / (0.22 * nx)) ** 2 + ((y - 0.4 * ny) / (0.3 * ny)) ** 2
                 + ((z - 0.5 * nz) / (0.35 * nz)) ** 2 < 1)
    b = 400.0 * (((x - 0.7 * nx) / (0.15 * nx)) ** 2 + ((y - 0.65 * ny) / (0.2 * ny)) ** 2
                 + ((z - 0.35 * nz) / (0.25 * nz)) ** 2 < 1)
    return (a + b + 2.0 * x).astype(dtype)


@pytest.fixture
def zyx():
    return blobs()


TF = {
    "name": "test",
    "space": "value",
    "color": [[0, 0.1, 0.2, 0.9], [200, 1.0, 0.6, 0.2], [460, 1.0, 1.0, 1.0]],
    "opacity": [[0, 0.0], [100, 0.0], [200, 0.3], [460, 0.8]],
    "emission": [],
}


@pytest.fixture
def tfd():
    return dict(TF)
