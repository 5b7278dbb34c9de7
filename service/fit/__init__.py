"""Fitting the eye's observation model on a labelled dataset and evaluating the eye (Section V).

- :mod:`.dataset`: the dataset format (``images/`` + ``labels.csv``).
- :mod:`.fitting`: the multinomial observation tables (Section V-C).
- :mod:`.folds`: which hold-out fold's model answers for which image.
- :mod:`.evaluate`: MI-POMDP vs the full-image baseline (Section V-F, Table II).
- :mod:`.calibrate`: the "no face" prior from face-free crops.
- :mod:`.sweep`: the speed-accuracy trade-off over scaleFactor (Fig. 15).
- :mod:`.plots`: their figures; :mod:`.commands`: ``digital-eye fit / evaluate / sweep / calibrate``.
"""
