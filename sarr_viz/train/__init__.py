"""Training: the BOP data loader and preprocessing (:mod:`.data`), and the trainer.

Importing this package is light; torch is imported by the submodules that need it.
"""
