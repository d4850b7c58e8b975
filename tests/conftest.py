"""Shared pytest fixtures."""

from __future__ import annotations

import rmcmpc.vector_width  # noqa: F401  (first: it must run before numba is imported)

# isort: split

import os
import subprocess
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.register_assert_rewrite("raw_fmu", "cli_run")

from raw_fmu import Unzipped, unzip  # noqa: E402

from plant_fmu.build import build_fmu  # noqa: E402


@pytest.fixture(scope="session")
def scheduler() -> Iterator[str]:
    """Address of a LocalCluster of two worker processes (one kernel thread each) shared by
    the session's tests that give ``--scheduler`` / ``scheduler=``: its workers start, and
    load the plant and the kernel, once."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40, env={"NUMBA_NUM_THREADS": "1"}) as cluster:
        yield cluster.scheduler_address


@pytest.fixture(scope="session")
def quadrotor_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of ``Quadrotor.fmu`` built once per test session into a temporary folder."""
    return build_fmu(tmp_path_factory.mktemp("plant_fmu"))


@pytest.fixture(scope="session")
def quadrotor_fmu3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of ``Quadrotor-fmi3.fmu`` (FMI 3.0 build) built once per test session."""
    return build_fmu(tmp_path_factory.mktemp("plant_fmu3"), fmi_version=3)


@pytest.fixture(scope="session")
def unzipped(quadrotor_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Unzipped:
    """The FMI 2.0 FMU extracted once: (folder, model description, name -> value reference)."""
    return unzip(quadrotor_fmu, tmp_path_factory.mktemp("quadrotor_unzipped"))


@pytest.fixture(scope="session")
def unzipped3(quadrotor_fmu3: Path, tmp_path_factory: pytest.TempPathFactory) -> Unzipped:
    """The FMI 3.0 FMU extracted once: (folder, model description, name -> value reference)."""
    return unzip(quadrotor_fmu3, tmp_path_factory.mktemp("quadrotor3_unzipped"))


@pytest.fixture(scope="session")
def full_vehicle_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of ``QuadrotorFull.fmu`` (the whole vehicle, FMI 2.0) built once per session."""
    from plant_fmu.build import FULL_VEHICLE

    return build_fmu(tmp_path_factory.mktemp("full_vehicle"), model=FULL_VEHICLE)


@pytest.fixture(scope="session")
def full_vehicle_fmu3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of ``QuadrotorFull-fmi3.fmu`` (the whole vehicle, FMI 3.0) built once per session."""
    from plant_fmu.build import FULL_VEHICLE

    return build_fmu(tmp_path_factory.mktemp("full_vehicle3"), fmi_version=3, model=FULL_VEHICLE)


# ------------------------------------------------------------ kernel warm-up
# A large session starts tests/warm_kernels.py at once: it compiles the lagged9 and
# float32 rollout kernels (the slowest compiles of a cold numba cache) on the other core
# while the first modules run; the modules that use them wait for it (warm_kernels.NEEDS).
# RMCMPC_TEST_WARM=0 turns it off; with a warm cache it only loads and ends.

_WARM = pytest.StashKey[dict]()  # the warm-up process and the kernels it has made


def pytest_collection_finish(session: pytest.Session) -> None:
    from warm_kernels import NEEDS

    modules = {Path(str(item.fspath)).stem for item in session.items}
    if (os.environ.get("RMCMPC_TEST_WARM", "1") == "0" or len(session.items) < 100
            or not modules & NEEDS.keys()):
        return
    proc = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("warm_kernels.py"))],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    session.config.stash[_WARM] = {"proc": proc, "ready": set()}


def pytest_runtest_setup(item: pytest.Item) -> None:
    from warm_kernels import NEEDS

    warm = item.config.stash.get(_WARM, {})
    proc = warm.get("proc")
    needs = set(NEEDS.get(Path(str(item.fspath)).stem, ()))
    ready: set[str] = warm.get("ready", set())
    while proc is not None and not needs <= ready:
        line = proc.stdout.readline()
        if not line:  # it ended (or failed): the tests compile what is missing themselves
            if proc.wait():
                warnings.warn(f"tests/warm_kernels.py failed (exit {proc.returncode}): the "
                              "tests compile the kernels themselves", stacklevel=1)
            warm.pop("proc")
            break
        ready.add(line.strip())


def pytest_sessionfinish(session: pytest.Session) -> None:
    proc = session.config.stash.get(_WARM, {}).pop("proc", None)
    if proc is not None:
        proc.kill()
        proc.wait()
