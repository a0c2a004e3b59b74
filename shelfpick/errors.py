"""Errors a user can act on, and the exit codes the CLI maps them to.

Every rejection names *where* the problem is (a file and a field path) so that a user with
many scene files can fix the right one without reading a traceback.
"""

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_PLAN = 3


class InputError(Exception):
    """Bad user input: a scene, a config or an argument. Maps to exit status 2."""

    def __init__(self, message: str, source: str | None = None):
        self.message = message
        self.source = source
        super().__init__(f"{source}: {message}" if source else message)

    def with_source(self, source: str) -> "InputError":
        return InputError(self.message, source)


class SceneError(InputError):
    """A scene file that does not satisfy `shelfpick.scene/1`; `field` is e.g. `objects[3].radius`."""

    def __init__(self, field: str, message: str, source: str | None = None):
        self.field = field
        super().__init__(f"{field}: {message}" if field else message, source)

    def with_source(self, source: str) -> "SceneError":
        err = SceneError(self.field, "", source)
        err.message = self.message
        err.args = (f"{source}: {self.message}",)
        return err


class ConfigError(InputError):
    """A configuration file with a missing, unknown or out-of-range key."""


class GenerationError(Exception):
    """The scene generator could not meet its constraints within its attempt budget."""
