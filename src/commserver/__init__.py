"""commserver: a standalone network service that emulates the radio between simulated robots.

It realises the "Communication Model for Cooperative Robotics Simulator" (Kansas State
University MSE thesis) as the thesis's own future-work design: the model runs as its own
server with three TCP endpoints (robots, environment, control panel).
"""

__version__ = "0.1.0"
