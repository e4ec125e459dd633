"""Table IV / Table VI / Fig. 5 evaluation harness: scores any policy bundle the paper's way."""
