"""The method: the thesis's stages in order (pipeline.py runs them), and the harmonic method."""
