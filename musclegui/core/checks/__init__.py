"""What is checked before and after a run: the case and its guide fibres, the memory budget, the trust figures."""
