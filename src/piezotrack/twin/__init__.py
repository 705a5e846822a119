"""piezotrack.twin."""
