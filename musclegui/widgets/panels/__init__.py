"""Dock panels: data tree, parameters, inspection, guide list, log."""
