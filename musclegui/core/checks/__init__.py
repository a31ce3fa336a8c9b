"""What is checked before and after a run: the case, the memory budget, the trust figures."""
