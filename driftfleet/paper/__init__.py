"""Reproduction of Section 7 of Bai et al. (2019): ``driftfleet bench paper``.

``scenarios`` regenerates the paper's random scenarios, ``study`` runs them, ``summary``
aggregates the runs, ``report`` writes tables and figures, ``reference`` holds the paper's own
numbers (Tables 1 and 2).
"""
