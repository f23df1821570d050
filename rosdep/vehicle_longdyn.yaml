# rosdep keys this package needs that the ROS rosdistro database (rosdep/python.yaml) does
# not define. Add this file as a rosdep source once, then `rosdep update`:
#
#   echo "yaml file://$HOME/ws/src/vehicle_longdyn/rosdep/vehicle_longdyn.yaml" | \
#     sudo tee /etc/ros/rosdep/sources.list.d/50-vehicle-longdyn.list
#   rosdep update
#
# Debian and Ubuntu package Dask and distributed (universe on Ubuntu 24.04); pyarrow and mcap
# are not packaged there, so they come from pip. Ubuntu 24.04 ships no numba at all (the
# rosdistro key python3-numba names an apt package noble does not have, so `rosdep install`
# fails on it): python3-numba-pip installs it from pip (numba >= 0.59 runs on Python 3.12 and
# on noble's numpy 1.26). pyarrow 26 refuses NumPy 1.x at import ("pyarrow requires NumPy 2.0
# or newer"), and noble's apt numpy is 1.26.4: the rule asks for pyarrow < 26 (rosdep's pip
# installer takes a requirement specifier). constraints-stock.txt pins what these give.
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
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]
python3-pyarrow-pip:
  debian:
    pip:
      packages: ['pyarrow<26']
  ubuntu:
    pip:
      packages: ['pyarrow<26']
