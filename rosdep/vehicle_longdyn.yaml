# rosdep keys this package needs that the ROS rosdistro database (rosdep/python.yaml) does
# not define. Add this file as a rosdep source once, then `rosdep update`:
#
#   echo "yaml file://$HOME/ws/src/vehicle_longdyn/rosdep/vehicle_longdyn.yaml" | \
#     sudo tee /etc/ros/rosdep/sources.list.d/50-vehicle-longdyn.list
#   rosdep update
#
# Debian and Ubuntu package Dask and distributed (universe on Ubuntu 24.04); pyarrow and mcap
# are not packaged there, so they come from pip (the versions requirements.txt pins).
python3-dask:
  debian: [python3-dask]
  ubuntu: [python3-dask]
python3-distributed:
  debian: [python3-distributed]
  ubuntu: [python3-distributed]
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
python3-pyarrow-pip:
  debian:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
