"""Fall detection and foot-pressure regularity verdicts for every simulated run."""
