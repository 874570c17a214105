"""Exceptions for bad user input.

The command line turns a :class:`PalpateInputError` into one line on stderr and exit code 2;
library users can catch it (it is a :class:`ValueError`).
"""


class PalpateInputError(ValueError):
    """Bad input from a user: a scenario, a recording or a command-line argument.

    The message names the file, key, row or column at fault and says what is allowed.

    Parameters
    ----------
    *args
        The message (one line), as for any exception.
    parameters : sequence of str, optional
        The Python parameters at fault, when the error is about a function's arguments.

    Attributes
    ----------
    parameters : tuple of str
        Those parameters, e.g. ``("model",)`` for ``palpate.identify(..., model="maxwell")``
        (empty for an error about a file or a key).  Convention: the message names each of
        them as ``name=`` -- ``"unknown model='maxwell'; allowed: kv, hc"``, ``"env_position=
        and contact= exclude each other"`` -- and the command line rewrites exactly those
        names as its flags (``--model 'maxwell'``, ``--env-position``):
        :func:`palpate.cli.commands.common.flag_wording`.
    """

    parameters: tuple = ()

    def __init__(self, *args, parameters=()):
        super().__init__(*args)
        self.parameters = tuple(parameters)


class ScenarioError(PalpateInputError):
    """A scenario key is unknown, has the wrong type or an out-of-range value."""


class RecordingError(PalpateInputError):
    """A recording cannot be read or has a missing or malformed column."""


class SweepSpecError(PalpateInputError):
    """A sweep specification names an unknown key, a bad range or a metric that does not exist."""


class DivergenceError(RuntimeError):
    """The closed loop diverged (a non-finite or absurd loop state): raised by
    ``palpate.simulate(..., strict=True)``.

    Parameters
    ----------
    run : palpate.Run
        The run up to the divergence.

    Attributes
    ----------
    run : palpate.Run
        The run up to the divergence (``run.diverged`` holds ``time``, ``step``, ``signal``).
    """

    def __init__(self, run):
        self.run = run
        super().__init__(describe_divergence(run.diverged))


def describe_divergence(d: dict) -> str:
    """One line for ``{"time", "step", "signal"}`` of a diverged run.

    Parameters
    ----------
    d : dict
        ``{"time", "step", "signal"}`` of the divergence.
    """
    what = ("a division by zero" if d["signal"] == "division by zero"
            else f"{d['signal']} is not finite or absurdly large")
    return f"the simulation diverged at t = {d['time']:.6g} s (step {d['step']}): {what}"
