"""piezotrack.deploy."""
