"""Kernels of :mod:`palpate.models`: the environment force laws (:mod:`.environment`,
:mod:`.laws`) and the elasto-plastic law with state (:mod:`.elastoplastic`)."""
