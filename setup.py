"""ament_python build of shell_manipulator_sim (also installable with plain pip)."""
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "shell_manipulator_sim"
HERE = Path(__file__).resolve().parent

# ROS node executables: `ros2 run shell_manipulator_sim <name>`. A node is listed here only once it exists.
NODE_EXECUTABLES: dict[str, str] = {
    "bag_player": f"{PACKAGE}.nodes.bag_player:main",
    "recorder": f"{PACKAGE}.nodes.recorder:main",
    "comparison": f"{PACKAGE}.nodes.comparison:main",
    "simulator": f"{PACKAGE}.nodes.simulator:main",
    "friction_identification": f"{PACKAGE}.nodes.friction_identification:main",
    "live_view": f"{PACKAGE}.nodes.live_view:main",
}

CONSOLE_SCRIPTS = [f"shell-manipulator = {PACKAGE}.cli:main"] + [
    f"{name} = {target}" for name, target in NODE_EXECUTABLES.items()
]


def share_tree(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries that install every file below `folder` into share/<pkg>/<folder>/..."""
    entries: dict[str, list[str]] = {}
    for path in sorted((HERE / folder).rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(f"share/{PACKAGE}/{rel.parent.as_posix()}", []).append(rel.as_posix())
    return sorted(entries.items())


def read_version() -> str:
    for line in (HERE / PACKAGE / "__init__.py").read_text().splitlines():
        if line.startswith("__version__"):
            return line.split("=", 1)[1].strip().strip('"')
    raise RuntimeError("no __version__ in __init__.py")


setup(
    name=PACKAGE,
    version=read_version(),
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *share_tree("msg_configs"),
        *share_tree("config"),
        *share_tree("bags"),
        *share_tree("layouts"),
        *share_tree("launch"),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="shell_manipulator_sim developers",
    maintainer_email="dev@shell-manipulator-sim.invalid",
    description="Hydraulic shell-manipulator rig emulator and sim-versus-rig comparison for ROS 2 Jazzy",
    license="Apache-2.0",
    python_requires=">=3.11",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
