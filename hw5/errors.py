"""One error base for the project; messages say what was wrong and what is valid."""


class HW5Error(Exception):
    """Base class of every error this project raises on purpose."""


class InputError(HW5Error, ValueError):
    """Bad user input: a file, an argument or a parameter. The CLI prints it as one line."""
