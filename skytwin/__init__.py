"""skytwin: digital-twin-assisted UAV trajectory design for low-altitude wireless networks."""

from skytwin.config import Config, ConfigError, load_config

__all__ = ["Config", "ConfigError", "load_config"]
__version__ = "0.1.0"
