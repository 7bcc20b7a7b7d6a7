"""The paper's experiments, one module each: ``run(agent, config, *, seed)``
returns a result dataclass with ``to_dict`` / ``from_dict``.

- :mod:`intuitive_physics`: real vs predicted one-step motion (Fig 2a, 2b);
- :mod:`virtual_episodes`: imagined episodes against real ones (Fig 3);
- :mod:`prediction_error`: RMSE of theta over horizons 1..7 (Table 1);
- :mod:`balancing`: keep the pole upright (Fig 4a, b);
- :mod:`controlled_tilt`: fall at a chosen angular velocity (Fig 4, 5a);
- :mod:`tilted_balancing`: hold the pole at an angle (Fig 4c, d, 5b).

The tabular Q-learning baseline lives in :mod:`sapsom_rs.baselines`.
"""
