"""The one error type for bad user input.

Every check of a value a person typed (a stage file, a command-line option, a
measured FRF file) raises :class:`InputError`, a :class:`ValueError` whose
message names the parameter and, for files, the file and the key or line.
The command line turns it into one line on stderr and exit code 2.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input; the message says which parameter, file, key or line.

    Examples
    --------
    >>> try:
    ...     raise InputError("stage.toml: [stage] M_x2 must be positive, got -1")
    ... except ValueError as err:
    ...     print(err)
    stage.toml: [stage] M_x2 must be positive, got -1
    """
