"""Analysis of runs: tracking errors, step-response figures and frequency responses.

* :mod:`piezotrack.analysis.metrics` — tracking errors (erms, emax, eaver);
* :mod:`piezotrack.analysis.response_metrics` — rise, settling and overshoot of a step;
* :mod:`piezotrack.analysis.frequency_response` — magnitude and phase from runs.
"""
