"""piezotrack.experiments."""
