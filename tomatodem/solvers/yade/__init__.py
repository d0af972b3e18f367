"""YADE backend: Debian's YADE 2023.02a, driven by a fixed Python script per deck."""

from .profile import PROFILE
from .template import TEMPLATE

__all__ = ["PROFILE", "TEMPLATE"]
