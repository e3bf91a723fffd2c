"""Shared fixtures. The tests import the magloc under test from PYTHONPATH (ctest sets it to
the build tree's python/ folder) and find the magloc binary through $MAGLOC_BIN."""
import os
import shutil

import numpy as np
import pytest

import magloc


@pytest.fixture(scope="session")
def rig():
    return magloc.Rig.load()


@pytest.fixture(scope="session")
def magloc_bin():
    path = os.environ.get("MAGLOC_BIN") or shutil.which("magloc")
    if not path or not os.path.exists(path):
        pytest.fail("the magloc binary is needed: set MAGLOC_BIN (ctest does)")
    return path


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
