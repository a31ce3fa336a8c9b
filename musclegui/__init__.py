"""musclegui: decompose muscle surface models into volume-filling muscle fibres.

The method is D. Cholt's 2013 thesis "Dekompozice modelu svalu na svalová
vlákna". :mod:`musclegui.core` is the headless engine, :mod:`musclegui.widgets`
the Qt desktop application built on it.
"""

__version__ = "0.1.0"
