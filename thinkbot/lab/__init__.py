"""Training and benchmarks: code that needs the simulator, kept out of the serving path.

- ``localizer_data``: localizer training examples from GridHome episodes and ALFRED
  trajectories (partial semantic maps, sub-goal texts, where the object really is);
- ``localizer_train``: trains the localizer network and writes its safetensors + config.json;
- ``localizer_benchmark``: ``thinkbot bench localizer`` (GridHome splits, imported ALFRED);
- ``completer_benchmark``: ``thinkbot bench completer`` (ALFRED and GridHome episodes).

They read GridHome (``thinkbot.sim``) and ALFRED to make data and score the models, which
``thinkbot.models`` must not: the service ships ``models`` with neither the simulator nor ALFRED,
and ``models`` imports only ``thinkbot.client``. May import ``models``, ``sim``, ALFRED and
``client``.
"""
