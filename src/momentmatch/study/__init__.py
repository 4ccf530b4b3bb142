"""The Monte Carlo study: configuration, execution and report."""
