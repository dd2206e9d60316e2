"""The closed sets of options and outcomes (``Literal``), one definition each.

For the configuration (:mod:`tropobound.config_types`) and the records (:mod:`tropobound.records`).
"""

from typing import Literal

__all__ = ["CoverageMethod", "LiftShape", "ModelKind", "PriceMethod"]

#: The tropospheric bound's kind (``bound.model``): the paper's FOGM, FOGM + white, FOGM + white + random walk.
ModelKind = Literal["fogm", "fogm_white", "fogm_white_rw"]

#: A lift's shape over frequency: the held-out units' spread there, or the same dB everywhere.
LiftShape = Literal["spread", "uniform"]

#: How a coverage lift was set: none asked, Wilks's order statistic, the generalized Pareto tail, the largest score.
CoverageMethod = Literal["none", "rank", "tail", "largest"]

#: How a level of the price curve would be set, or ``refused`` where the units cannot bound it.
PriceMethod = Literal["rank", "tail", "largest", "refused"]
