"""Shared pytest fixtures."""

from __future__ import annotations

import rmcmpc.vector_width  # noqa: F401  (first: it must run before numba is imported)

# isort: split

from pathlib import Path

import pytest

pytest.register_assert_rewrite("raw_fmu", "cli_run")

from raw_fmu import Unzipped, unzip  # noqa: E402

from plant_fmu.build import build_fmu  # noqa: E402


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
