"""One error base for the project; messages say what was wrong and what is valid."""


class RobokitError(Exception):
    """Base class of every error this project raises on purpose."""


class InputError(RobokitError, ValueError):
    """Bad user input: a file, an argument or a parameter. The CLI prints it as one line."""
