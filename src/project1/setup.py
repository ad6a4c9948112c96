from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import find_packages, setup

# Every package under src/ (the ROS-free layers and ros1): catkin's install space gets them
# all. The ROS-free layers alone install as project1-core (the repository's pyproject.toml).
setup(**generate_distutils_setup(packages=find_packages('src'), package_dir={'': 'src'}))
