"""piezotrack.learn."""
