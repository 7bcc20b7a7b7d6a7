"""The paper's reproduction (``sapsom reproduce``, ``train``, ``evaluate``, ``plot``).

- :mod:`~sapsom_rs.paper.reproduce`: the paper's schedule, every experiment, ``results.json``;
- :mod:`~sapsom_rs.paper.experiments`: the experiments, one module each;
- :mod:`~sapsom_rs.paper.beyond`: the improved recipe and its ablation beside the paper's agent;
- :mod:`~sapsom_rs.paper.report`: ``report.md`` beside the paper's numbers;
- :mod:`~sapsom_rs.paper.plots`: the figures, drawn from ``results.json`` alone.
"""
