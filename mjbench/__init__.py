"""mjbench: a MuJoCo testbed for distributed and adaptive control of multiagent systems.

Data flow: scenario YAML -> validated Scenario -> model builder (MJCF via MjSpec)
-> simulation with the controllers at the MuJoCo step -> log -> metrics, figures, video.
"""

__version__ = "0.1.0"
