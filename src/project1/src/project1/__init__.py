# project1 may come in portions: this package's layers (a pip install of project1-core, or
# the catkin source tree) and the messages a catkin devel space or a ROS 2 package generates
# (project1.msg, project1.srv): every `project1` folder on sys.path is part of it.
__path__ = __import__('pkgutil').extend_path(__path__, __name__)
