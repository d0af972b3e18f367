"""Errors a user can act on. Each names the offending field and what is allowed."""


class CaseError(ValueError):
    """A case value (or any user input) outside what the tool accepts.

    ``field`` is the dotted path of the value in the case (e.g. ``bonds.xylem_xylem.kn_N_m3``),
    so the message points the user at the line to fix.
    """

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class SolverError(RuntimeError):
    """A solver run that did not produce a usable result (crash, blow-up, lost particles)."""
