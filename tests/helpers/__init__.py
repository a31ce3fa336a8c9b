"""Helpers the test modules share: one place for each, so that no test module imports another's internals."""
