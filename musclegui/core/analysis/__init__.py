"""What is made from a result: architecture figures and plots, direction fields, FE files, DTI checks."""
