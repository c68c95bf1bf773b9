"""Error hierarchy. The CLI turns each :class:`SubstrateError` into one line and exit code 2."""


class SubstrateError(Exception):
    """Base class of every error a user can cause."""


class DesignError(SubstrateError, ValueError):
    """A design value breaks a rule (the message names the value and the rule)."""


class ContradictionError(DesignError):
    """Three or more cap quantities were given that do not describe one cap."""

    def __init__(self, message: str, report: dict):
        super().__init__(message)
        self.report = report


class OptionError(SubstrateError, ValueError):
    """A command or build option breaks a rule (toner side, printer factor, sheet, format)."""


class OutputError(SubstrateError, OSError):
    """An output place cannot be written: not a regular file or folder, no permission, no
    space, or in use by another build."""


class OutputExistsError(OutputError, FileExistsError):
    """The output folder holds files and overwriting was not asked for."""


class ScanError(SubstrateError, ValueError):
    """A scan file cannot be used."""


class ScanNotRecognised(ScanError):
    """No reader knows the file: it is not in any format this tool reads."""


class ScanCorrupt(ScanError):
    """A reader knows the format, but the file is broken, truncated or holds no usable data."""


class ExportError(SubstrateError, RuntimeError):
    """Writing an output file failed."""


class ReflectanceError(SubstrateError, ValueError):
    """A reflectance function (PTM, .lp and its images) cannot be used, or a reflectance film
    option breaks a rule."""


class ReflectanceCorrupt(ReflectanceError):
    """A reflectance file of a known format is broken, truncated or holds no usable data."""
