"""arcnav: path planning and navigation for elongate multi-legged robots.

The robots steer by changing the shape of their body wave. A third "turning wave"
of amplitude A3 makes the robot follow a circular arc per gait cycle; arcnav
simulates that with geometric mechanics, builds a primitive library from it,
plans sequences of whole gait cycles around obstacles and visualises the result.
"""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("arcnav")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0"

__all__ = ["__version__"]
