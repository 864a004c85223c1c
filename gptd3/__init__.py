"""gptd3: reference open implementation of GPTD3 (Zhang et al., J. Sens. Actuator Netw. 2025, 14(3), 51).

Gaussian-process dynamics models of differential-drive robots, a single-robot TD3 tracking policy trained
in them (stage 1) and a shared TD3 compensation policy for leader-follower formations (stage 2).
Modules are split by concept; see README.md for the map.
"""

__version__ = "0.1.0"
