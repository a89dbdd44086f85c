"""The studies a build reports: the suite, bisections, linear cross-check, period and finite-time studies, metrics."""
