"""arcnav: path planning and navigation for elongate multi-legged robots.

The robots steer by changing the shape of their body wave. A third "turning wave"
of amplitude A3 makes the robot follow a circular arc per gait cycle; arcnav
simulates that with geometric mechanics, builds a primitive library from it,
plans sequences of whole gait cycles around obstacles and visualises the result.
"""

# the one place the version is written (pyproject.toml reads it: [tool.setuptools.dynamic]); a constant,
# not importlib.metadata, which costs a scan of the installed distributions at every start-up
__version__ = "0.1.0"

__all__ = ["__version__"]
