"""Shared pytest fixtures."""

from __future__ import annotations

import rmcmpc.vector_width  # noqa: F401  (first: it must run before numba is imported)

# isort: split

from pathlib import Path

import pytest

from plant_fmu.build import build_fmu


@pytest.fixture(scope="session")
def quadrotor_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of ``Quadrotor.fmu`` built once per test session into a temporary folder."""
    return build_fmu(tmp_path_factory.mktemp("plant_fmu"))


@pytest.fixture(scope="session")
def quadrotor_fmu3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of ``Quadrotor-fmi3.fmu`` (FMI 3.0 build) built once per test session."""
    return build_fmu(tmp_path_factory.mktemp("plant_fmu3"), fmi_version=3)
