"""The ``tomatodem`` command. Each command group lives in its own module of this package."""

import importlib

import click

from ..errors import CaseError, SolverError
from ._output import fail

# (module, click object name): registered lazily so one broken optional backend does not
# take the whole CLI down, and `tomatodem --help` stays fast.
_COMMANDS = [
    ("case", "case"),
    ("doe", "doe"),
    ("rsm", "rsm"),
    ("specimen", "specimen"),
    ("deck", "deck"),
    ("shear", "shear"),
    ("bend", "bend"),
    ("roots", "roots"),
    ("runs", "runs"),
    ("synth", "synth"),
    ("diagnose", "diagnose"),
    ("calibrate", "calibrate"),
    ("check", "check"),
    ("compare", "compare"),
]


class _Lazy(click.Group):
    def list_commands(self, ctx):
        return [name for _, name in _COMMANDS if self._load(name) is not None]

    def get_command(self, ctx, name):
        return self._load(name)

    @staticmethod
    def _load(name):
        for module, attr in _COMMANDS:
            if attr == name:
                try:
                    mod = importlib.import_module(f".{module}", __name__)
                except ModuleNotFoundError as exc:
                    if exc.name == f"{__name__}.{module}":
                        return None  # command group not built yet
                    raise
                return getattr(mod, attr)
        return None


@click.group(cls=_Lazy)
@click.version_option(package_name="tomatodem")
def cli():
    """Bonded-particle DEM workbench for plant stems."""


def main():
    try:
        cli(standalone_mode=True)
    except CaseError as exc:
        fail(str(exc))
    except SolverError as exc:   # a run failed: not bad input, so exit 1
        fail(str(exc), code=1)
