"""The exceptions of facl: each names what the command line names in its one-line error."""


class FaclError(Exception):
    """Anything facl refuses or fails at."""


class ConfigError(FaclError, ValueError):
    """A key of an input file (or a ``set=`` override) that is wrong: ``file``, ``key``, ``message``."""

    def __init__(self, text, file, key, message):
        super().__init__(text)
        self.file, self.key, self.message = file, key, message


class ArgumentError(FaclError, ValueError):
    """An argument facl cannot take, named as given (``argument``: ``--set game.penalt=0.3``,
    as the command line names a ``set=`` entry), and what is allowed; ``key`` is the key a
    ``set=`` entry names (``game.penalt``), else None."""

    def __init__(self, text, argument, message):
        super().__init__(text)
        self.argument, self.message = argument, message
        self.key = argument[len("--set "):].split("=")[0] if argument.startswith("--set ") else None


class FileError(FaclError, OSError):
    """A file that cannot be read or written: ``path``."""

    def __init__(self, text, path):
        super().__init__(text)
        self.path = path


class RunError(FaclError, RuntimeError):
    """A failure of the work itself, not of its input."""


class GpuError(RunError):
    """The GPU path failed."""


class Interrupted(FaclError):
    """The work was stopped after saving it; the same call with ``resume=True`` goes on."""
