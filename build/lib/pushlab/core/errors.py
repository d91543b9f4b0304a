"""The one kind of error a user is told about in a line: bad input.

Every reader and checker (config, scenario, knowledge base, camera, command line) raises a
subclass, so the command line reports them all the same way, ``error: ...`` and exit status
2, without importing the modules that raise them.
"""


class InputError(ValueError):
    """Bad input from the user (a file, a value, a device, an option): its message is one line."""
