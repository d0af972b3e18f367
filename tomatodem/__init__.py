"""tomatodem: bonded-particle DEM models of plant stems, calibrated against shear tests."""

from pathlib import Path

__version__ = "0.1.0"

# Repository-level resources (templates, reference data) sit beside the package in an
# editable install; the project is used from its checkout (make setup), not from a wheel.
REPO_ROOT = Path(__file__).resolve().parent.parent
TEMPLATES_DIR = REPO_ROOT / "templates"
REFERENCE_DIR = REPO_ROOT / "reference"
