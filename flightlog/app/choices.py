"""The names the command line offers as choices, in a module that imports nothing.

``flightlog --help`` builds every subcommand's parser from modules like this one, so it never
loads numpy, pandas or numba; the modules that act on these names re-export them.
"""

from flightlog.replay.names import spelling_table

#: ``export --format``
EXPORT_FORMATS = ("csv", "parquet")

#: ``compare --by``: what makes a group of flights
GROUP_BY = ("firmware", "gains", "params", "label", "dir", "run", "tuning", "robustness")

#: ``compare --metric``: the statistics a comparison can be made on
STATISTICS = ("mean_abs_error", "std_error", "percent_of_mean_actual", "bias", "rmse",
              "max_abs_error", "p95_abs_error")

#: ``compare --metric`` statistics of the replay's fidelity per flight and axis (the store's
#: ``fidelity`` rows, phase ``replay``): ``ratio`` = rmse(simulated vs recorded) / rmse(setpoint vs recorded)
FIDELITY_STATISTICS = ("ratio",)

#: the self-replay goal (issue 11): an ``as_flown`` ratio at or below it explains the flight on that
#: axis, and only there are the counterfactual runs' numbers about the flight (report, compare)
RATIO_GOAL = 0.3

#: ``--replay`` run names (CLI spelling -> stored run name), from the replay's controller table
REPLAY_RUNS = spelling_table()
