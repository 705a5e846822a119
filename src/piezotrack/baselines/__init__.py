"""piezotrack.baselines."""
