"""Moved to :mod:`bellkit.ope` (:mod:`bellkit.ope.bandit`); this path works until bellkit 0.3.0."""

from bellkit._moved import forward

_RETIRED = {
    "LoggedBandit": "use bellkit.ope.BanditLog(action, reward, pscore, context)",
    "ips": "use bellkit.ope.evaluate(log, action_dist, ['ipw'])['ipw']",
    "snips": "use bellkit.ope.evaluate(log, action_dist, ['snipw'])['snipw']",
    "doubly_robust": "use bellkit.ope.evaluate(log, action_dist, ['dr'], reward_model=q_hat)['dr']",
}

__getattr__ = forward(
    __name__,
    {
        **dict.fromkeys(
            ("evaluate", "ESTIMATORS", "DEFAULT_ESTIMATORS", "Estimator", "slope"), "bellkit.ope.bandit"
        ),
        **dict.fromkeys(("BanditLog", "Estimate", "relative_error"), "bellkit.ope"),
    },
    _RETIRED,
)
