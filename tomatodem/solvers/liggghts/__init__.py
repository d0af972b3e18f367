"""LIGGGHTS backend: Debian's LIGGGHTS plus the project's bond fix (liggghts-fix/)."""

from .profile import LiggghtsProfile
from .template import LiggghtsTemplate

TEMPLATE = LiggghtsTemplate()
PROFILE = LiggghtsProfile()
