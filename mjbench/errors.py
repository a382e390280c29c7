"""Errors that the command line turns into one clear line and exit code 2."""


class MjbenchInputError(Exception):
    """Bad user input (a scenario, an override, an option): the message says what and how to fix it."""
