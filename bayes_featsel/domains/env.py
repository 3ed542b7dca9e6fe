"""The factory's gymnasium env under its former name: re-exports :mod:`.factory.env`.

The env moved to :mod:`bayes_featsel.domains.factory.env` when the factory became a folder of
its own.  This module stays so that what was written against the old name keeps working:
importing it registers the env (it imports the new module), so
``gym.make("bayes_featsel.domains.env:bayes_featsel/Factory-v0")`` and
``import bayes_featsel.domains.env`` then ``gym.make(ENV_ID)`` work as before, and
``FactoryEnv``, ``ENV_ID``, ``register`` and ``ENV_BYTES_PER_STATE`` are the new module's
objects (one class: pickles and ``isinstance`` see no difference).
"""

from __future__ import annotations

# ENV_BYTES_PER_STATE and register: importable here as before, not public API (``x as x``
# marks an explicit re-export)
from bayes_featsel.domains.factory.env import ENV_BYTES_PER_STATE as ENV_BYTES_PER_STATE
from bayes_featsel.domains.factory.env import ENV_ID, FactoryEnv
from bayes_featsel.domains.factory.env import register as register

__all__ = ["ENV_ID", "FactoryEnv"]
