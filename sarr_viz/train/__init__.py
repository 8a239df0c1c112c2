"""Training: the BOP data loader and preprocessing, the network, the loop, predict and compare.

Layers, each importing only those before it: :mod:`.config` -> :mod:`.model` ->
:mod:`.checkpoint` -> :mod:`.data` -> :mod:`.losses` -> :mod:`.predict` -> :mod:`.loop` ->
:mod:`.compare` (:mod:`.distributed` is machinery below them).  Importing this package is
light; torch is imported by the submodules that need it.
"""
