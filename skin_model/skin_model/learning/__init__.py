"""The stiffness learning sequence (2019 §V-B), a package: the module it was, re-exported."""

from skin_model.learning.sequence import *  # noqa: F403
