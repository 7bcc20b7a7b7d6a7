"""The old home of :mod:`sapsom_rs.paper.experiments`, kept only for the command that
README.md and BENCHMARKS.md give: ``python -m sapsom_rs.experiments.pendulum_prediction``.
The experiments themselves are imported from :mod:`sapsom_rs.paper.experiments`."""
