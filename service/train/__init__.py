"""Training the digital eye's policy kernel by policy gradient on its fitted tables
(``digital-eye train-kernel``, ``plot-kernel``, ``use-kernel``).

* :mod:`.eye_training` -- the eye simulated from its multinomial tables, and the trainer.
* :mod:`.plots`, :mod:`.commands` -- the kernel figure and the CLI.
"""
