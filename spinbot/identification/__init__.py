"""Identification of the Spinbot's inverse dynamics (homework 5.1c-f), one job per module:

* :mod:`~spinbot.identification.terms`: the linear model's terms and regressors;
* :mod:`~spinbot.identification.lsq`: streaming least squares (OLS or feasible GLS);
* :mod:`~spinbot.identification.covariance`: per-joint sandwich and Newey-West covariances;
* :mod:`~spinbot.identification.result`: :class:`Fit` and its verdicts;
* :mod:`~spinbot.identification.signals`: sampling period, differentiation, position noise;
* :mod:`~spinbot.identification.termtest`: which grey-box terms the data supports;
* :mod:`~spinbot.identification.iv`: instrumental variables (IDIM-IV);
* :mod:`~spinbot.identification.compare`: least squares against IV on synthetic data;
* :mod:`~spinbot.identification.streaming`: sharded datasets, shard by shard;
* :mod:`~spinbot.identification.config`: the options of one identification.

:func:`spinbot.identify.identify` is the entry point.
"""
