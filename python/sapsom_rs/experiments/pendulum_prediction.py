"""``python -m sapsom_rs.experiments.pendulum_prediction``: the command of
:mod:`sapsom_rs.paper.experiments.pendulum_prediction`, under its old name."""

from sapsom_rs.paper.experiments.pendulum_prediction import main

if __name__ == "__main__":
    main()
