"""Shared fixtures: where the reference meshes are, and skipping cleanly where they are not.

The suite keeps compiled programs on disk as :func:`jaxdenoise.pipeline.enable_compilation_cache`
does for the library's own runs (``$JAXDENOISE_CACHE``, else ``~/.cache/jaxdenoise/xla``), from
the first test on rather than from the first ``denoise``: a second run skips most compiling.
``JAXDENOISE_CACHE=off`` runs it cold.
"""

from pathlib import Path

import pytest

from jaxdenoise.datasets import default_meshes_dir


def pytest_sessionstart(session):
    from jaxdenoise import pipeline

    pipeline.enable_compilation_cache()


@pytest.fixture(scope="session")
def shared_meshes() -> Path:
    found = default_meshes_dir()
    if found is None:
        pytest.skip("reference meshes not found (set JAXDENOISE_MESHES or place ../shared/meshes)")
    return found
