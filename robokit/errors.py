"""The project's error kinds, each with its own exit status (docs/errors.md has the table).

=====================  ======  ===========================================================
class                  status  meaning
=====================  ======  ===========================================================
:class:`InputError`    2       something the user can fix: an argument, a file, an output
                               location, work too big for the machine
:class:`NotConverged`  3       done, but an iterative method stopped before its tolerance
:class:`ClusterError`  4       Ray failed: a task failed after every retry, a worker died,
                               a local Ray could not start
:class:`NumericalError` 5      the numbers cannot give an answer: a singular or
                               ill-conditioned matrix, a non-finite intermediate
=====================  ======  ===========================================================

``robokit.cli.run`` prints every one of them as one line, ``PROG: KIND: message`` (``KIND`` is
``error`` for input, ``not converged``, ``cluster error``, ``numerical error``), and exits
with the class's :attr:`~RobokitError.exit_status`.

Work that finished before a failure travels on the exception, frozen: ``partial`` is a tuple
(in item order, ``None`` where an item failed), given when the error is built and read-only
afterwards::

    raise ClusterError("2 of 10 trials failed", partial=tuple(results))
"""

from __future__ import annotations


class RobokitError(Exception):
    """Base class of every error this project raises on purpose.

    ``partial``: results that finished before the failure, a tuple (empty when none), set
    when the error is built and read-only afterwards."""

    #: the exit status of a command that ends with this error
    exit_status = 2
    #: how the CLI line names the error kind (``PROG: KIND: message``)
    kind = "error"

    def __init__(self, *args: object, partial: tuple | list | None = None):
        super().__init__(*args)
        self._partial = tuple(partial) if partial is not None else ()

    @property
    def partial(self) -> tuple:
        return self.__dict__.get("_partial", ())


class InputError(RobokitError, ValueError):
    """Bad user input: a file, an argument or a parameter. The CLI prints it as one line."""

    exit_status = 2


class NotConverged(RobokitError):
    """An iterative method stopped at its cap before its tolerance; ``partial`` holds what it
    reached (the CLI writes the results first, then exits 3 with one line)."""

    exit_status = 3
    kind = "not converged"


class ClusterError(RobokitError, RuntimeError):
    """Ray could not run the work: a task that failed after every retry, a worker that died,
    a local Ray that would not start. ``partial``: the results that finished."""

    exit_status = 4
    kind = "cluster error"


class NumericalError(RobokitError, ArithmeticError):
    """The numbers admit no answer: a singular or ill-conditioned matrix, a non-finite
    intermediate. Usually fixed by more or better-exciting data, or a smaller model."""

    exit_status = 5
    kind = "numerical error"


#: every kind, for the docs and the tests
KINDS = (InputError, NotConverged, ClusterError, NumericalError)
