"""Test-suite set-up: network safety first, then shared fixtures."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

# Every ROS participant a test creates stays on loopback, in a domain of its own (per xdist worker).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.setdefault("MPLBACKEND", "Agg")

from shell_manipulator_sim import resources, testing  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


AUDIT_ENV = "SHELL_MANIPULATOR_SIM_TEST_PERTURBATION"


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "nominal_trajectory: compares with the unperturbed run by construction "
                            f"(not perturbed by {AUDIT_ENV})")
    # As root: a private network namespace with only lo for this process and every child (xdist workers,
    # node subprocesses). Nothing a test starts can then send a packet beyond this machine's loopback.
    testing.enter_private_network()
    os.environ["ROS_DOMAIN_ID"] = str(testing.test_domain_id())
    _install_audit_perturbation()


@pytest.fixture
def domain_id() -> int:
    return testing.test_domain_id()


@pytest.fixture
def ros():
    """An rclpy context on this worker's domain, torn down after the test."""
    with testing.ros_context() as ctx:
        yield ctx


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data; tests that need it skip, naming the path, only when it is absent."""
    path = resources.shared_data_dir()
    if not path.is_dir():
        pytest.skip(f"shared data not found at {path}")
    return path


def require_shared(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared data file not found: {path}")
    return path



_audit = {"member": None, "paused": False}


def _install_audit_perturbation() -> None:
    """SHELL_MANIPULATOR_SIM_TEST_PERTURBATION=M: every in-process simulation that does not choose its own
    ensemble member runs as member M (studies/ensemble.py: initial state and first step perturbed at the level
    of the integration tolerance), module-scoped fixtures included. A test that still passes does not hang on
    one trajectory of the chaotic contact dynamics; one that fails reads a figure off a single trajectory
    (issue 17). Tests marked nominal_trajectory compare with the unperturbed run by construction."""
    member = os.environ.get(AUDIT_ENV, "")
    if not member:
        return
    from shell_manipulator_sim.model import simulation
    from shell_manipulator_sim.studies.ensemble import Perturbation

    _audit["member"] = int(member)
    original = simulation.Simulator.__init__

    def perturbed(self, *args, perturbation=None, **kwargs):
        if perturbation is None and not _audit["paused"]:
            perturbation = Perturbation(_audit["member"])
        original(self, *args, perturbation=perturbation, **kwargs)

    simulation.Simulator.__init__ = perturbed


@pytest.fixture(autouse=True)
def _nominal_trajectory(request):
    paused = request.node.get_closest_marker("nominal_trajectory") is not None
    _audit["paused"] = paused
    yield
    _audit["paused"] = False
