"""paperrepro: reproduction of supervised MLP joint models for a 12-DoF sprawling quadruped."""

__version__ = "0.1.0"
