"""Configuration: declared parameters and launch files."""

from shared.config.params import Config, ConfigError, Param, Params, param

__all__ = ["Config", "ConfigError", "Param", "Params", "param"]
