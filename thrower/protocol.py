"""The homework's protocol and its configurations, in one table that the experiments, the
tune's reference rows and the report import (no heavy imports here).

:data:`HOMEWORK` is 5.3b-e, :data:`COMPARE` the method comparison (the episodic policy-search
family at the same budget), :data:`REFERENCES` the rows ``thrower tune`` reruns beside its
samples. Each entry is ``key -> (label, SearchConfig keyword arguments)``; the protocol
(trials, iterations, episodes, seed, sigma0 10) comes from a :class:`SweepConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

from robokit.config import check_fields, option
from thrower.search.config import SearchConfig

#: the homework's initial exploration std (mu_0 = 0)
SIGMA0 = 10.0


@dataclass(frozen=True)
class SweepConfig:
    """The protocol shared by every configuration of a sweep."""

    trials: int = option(10, integer=True, low=1, help="independent trials per configuration")
    iterations: int = option(100, integer=True, low=1,
                             help="iterations per trial (of the configurations with the "
                                  "protocol's episodes; the others keep the same budget)")
    episodes: int = option(25, integer=True, low=1, help="episodes (rollouts) per iteration")
    seed: int = option(0, integer=True, low=0,
                       help="master seed (>= 0); trial i of every configuration uses "
                            "SeedSequence(seed).spawn(trials)[i] (common random numbers)")

    def __post_init__(self):
        check_fields(self)

    @property
    def budget(self) -> int:
        """Episodes per trial."""
        return self.iterations * self.episodes

    def search(self, episodes: int | None = None, label: str = "", **kw) -> SearchConfig:
        """A search configuration with this protocol (sigma0 10, the homework's). With
        ``episodes`` other than the protocol's, the iterations keep the budget
        (budget // episodes)."""
        ep = self.episodes if episodes is None else episodes
        its = self.iterations if ep == self.episodes else max(1, self.budget // ep)
        return SearchConfig(trials=self.trials, iterations=its, episodes=ep, seed=self.seed,
                            label=label, **{"sigma0": SIGMA0, **kw})


#: 5.3b-e: the five configurations of the homework's sweep
HOMEWORK: dict[str, tuple[str, dict]] = {
    "b_alpha0.1_nobaseline": ("(b) alpha 0.1, no baseline", dict(alpha=0.1, baseline="none")),
    "c_alpha0.1_baseline": ("(c) alpha 0.1, mean baseline", dict(alpha=0.1, baseline="mean")),
    "d_alpha0.2_baseline": ("(d) alpha 0.2, mean baseline", dict(alpha=0.2, baseline="mean")),
    "d_alpha0.4_baseline": ("(d) alpha 0.4, mean baseline", dict(alpha=0.4, baseline="mean")),
    "e_alpha0.4_learned_sigma": ("(e) alpha 0.4, learned sigma (sigma >= 1)",
                                 dict(alpha=0.4, baseline="mean", learn_sigma=True,
                                      sigma_min=1.0)),
}

#: the comparison: the homework's methods with their fixes, then the rest of the family, each
#: with its paper's settings where the paper gives them, at the homework's budget
COMPARE: dict[str, tuple[str, dict]] = {
    "d_alpha0.4_baseline": HOMEWORK["d_alpha0.4_baseline"],  # vanilla PG, the family's first
    "e_alpha0.4_learned_sigma_slow": (
        "(e') pg alpha 0.4, learned sigma, alpha_sigma 0.01",
        dict(alpha=0.4, baseline="mean", learn_sigma=True, alpha_sigma=0.01, sigma_min=1.0)),
    "natural_learned_sigma": (
        "(f) natural gradient alpha 0.004, learned sigma, alpha_sigma 0.0002",
        dict(method="natural", alpha=0.004, baseline="mean", learn_sigma=True,
             alpha_sigma=0.0002, sigma_min=1.0)),
    "reps_eps1": ("REPS, epsilon 1", dict(method="reps", epsilon=1.0, sigma_min=0.1)),
    "cmaes": ("CMA-ES, population 25", dict(method="cmaes")),
    "power": ("PoWER, best 10, h 10", dict(method="power")),
    "pibb": ("PI-BB (PI2-CMA, diagonal), h 10", dict(method="pibb")),
    "cem": ("CEM, elites 20 %, smoothing 0.7", dict(method="cem")),
    "snes": ("separable NES, population 25", dict(method="snes")),
    "pgpe": ("PGPE, symmetric, 10 pairs per iteration", dict(method="pgpe", episodes=20)),
}

#: the tune's reference rows: configurations of the tables above, rerun at the tune's budget
REFERENCES = ("d_alpha0.4_baseline", "e_alpha0.4_learned_sigma_slow", "natural_learned_sigma",
              "reps_eps1", "cmaes", "power", "pibb", "cem", "snes", "pgpe")

#: the homework's figures: file -> (configuration keys, title)
FIGURES = {
    "b_no_baseline.png": (["b_alpha0.1_nobaseline"], "5.3b alpha 0.1, no baseline"),
    "c_baseline.png": (["b_alpha0.1_nobaseline", "c_alpha0.1_baseline"],
                       "5.3c alpha 0.1 with and without baseline"),
    "d_learning_rates.png": (["c_alpha0.1_baseline", "d_alpha0.2_baseline",
                              "d_alpha0.4_baseline"], "5.3d learning rates, with baseline"),
    "e_learned_sigma.png": (["d_alpha0.4_baseline", "e_alpha0.4_learned_sigma",
                             "e_alpha0.4_learned_sigma_slow"],
                            "5.3e learned sigma vs fixed sigma, alpha 0.4"),
    "f_natural_gradient.png": (["d_alpha0.4_baseline", "e_alpha0.4_learned_sigma_slow",
                                "natural_learned_sigma"],
                               "5.3f natural vs vanilla gradient, fixed and learned sigma"),
}
COMPARE_FIGURE = "compare_methods.png"
#: the configurations of the comparison's figure (one curve per method)
COMPARE_CURVES = ("d_alpha0.4_baseline", "e_alpha0.4_learned_sigma_slow", "natural_learned_sigma",
                  "reps_eps1", "cmaes", "power", "pibb", "cem", "snes", "pgpe")

TABLES = {"homework": HOMEWORK, "compare": COMPARE}
LABELS = {k: label for table in TABLES.values() for k, (label, _) in table.items()}


def configs(part: str, sweep: SweepConfig | None = None) -> dict[str, SearchConfig]:
    """The configurations of ``part`` ('homework' or 'compare') with this sweep's protocol."""
    s = sweep or SweepConfig()
    return {k: s.search(label=label, **kw) for k, (label, kw) in TABLES[part].items()}


def config(key: str, sweep: SweepConfig | None = None) -> SearchConfig:
    """One configuration of either table, by key."""
    for part, table in TABLES.items():
        if key in table:
            return configs(part, sweep)[key]
    raise KeyError(key)
