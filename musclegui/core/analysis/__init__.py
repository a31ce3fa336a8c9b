"""What is made from a result: reports, architecture figures and plots, direction fields, FE files, DTI checks."""
