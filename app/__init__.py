"""The HTTP service and the command line: composes :mod:`perception` and :mod:`reasoner`."""
