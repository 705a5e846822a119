"""piezotrack.io."""
