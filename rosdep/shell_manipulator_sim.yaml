# rosdep keys of shell_manipulator_sim's package.xml that the ROS rosdistro does not define (the `-pip` keys):
# each installs the PyPI package at the pin of requirements.txt / constraints.txt. Use it as an extra rosdep
# source before `rosdep install --from-paths src --ignore-src`:
#   echo "yaml file://$PWD/src/shell_manipulator_sim/rosdep/shell_manipulator_sim.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-shell-manipulator-sim.list && rosdep update
# (test/test_package_xml.py checks every -pip key of package.xml is defined here, with its pinned package)
python3-llvmlite-pip:
  debian:
    pip:
      packages: [llvmlite==0.50.0]
  ubuntu:
    pip:
      packages: [llvmlite==0.50.0]
python3-threadpoolctl-pip:
  debian:
    pip:
      packages: [threadpoolctl==3.8.0]
  ubuntu:
    pip:
      packages: [threadpoolctl==3.8.0]
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed==2026.11.0]
  ubuntu:
    pip:
      packages: [distributed==2026.11.0]
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk==0.30.3]
  ubuntu:
    pip:
      packages: [foxglove-sdk==0.30.3]
