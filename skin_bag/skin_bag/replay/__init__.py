"""The offline replay of a bag (``replay``), a package: the module it was, re-exported."""

from skin_bag.replay.estimator import *  # noqa: F403
