"""From a name or a file to a TensorDict policy: saved networks, grids, the registry.

``files`` is the one checked loader of everything the tool reads back (policies, grids,
checkpoints: ``torch.load(weights_only=True)`` and a format tag); ``learned`` rebuilds a
trained network or a grid behind the controllers' keys with its own action path;
``registry`` resolves every controller name the commands accept.
"""
